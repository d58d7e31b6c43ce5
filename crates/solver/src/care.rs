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
//! Newton step, and a step larger than `newton_step_tolerance` (1e-7) relative is followed
//! by another, because the CAREX residual can be at rounding level while `X` is still
//! wrong in its 9th digit. Uncontrollable stable modes need no special care: they are
//! eigenvalues of `H` off the imaginary axis. A problem whose solution is large against
//! the data is symplectically rescaled (`X = D X_s D`) before it is solved. The kernels
//! are in `kernel::{sign, newton, riccati}`; this module validates, dispatches, diagnoses
//! a failure and reports.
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

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim, DimAdd, OMatrix};

use crate::check;
use crate::kernel::newton::{self, Reduced};
use crate::kernel::riccati::{self, Certificate, Failure};
use crate::kernel::schur::{sweep_limit, Schur};
use crate::kernel::{self, dispatch, load, positive_definite_shifted, sign, store, Kernel};
use crate::lyap::{self, Lyap, LyapReport, LyapSettings};
use crate::{NoStabilizingCause, SolverError, Status, Workspace};

/// Defaults of [`CareSettings`].
const DEFAULT_SYMMETRY_TOLERANCE: f64 = 1e-10;
const DEFAULT_PSD_TOLERANCE: f64 = 1e-10;
const DEFAULT_SIGN_TOLERANCE: f64 = 1e-12;
const DEFAULT_SIGN_STALL_TOLERANCE: f64 = 1e-6;
const DEFAULT_SIGN_MAX_ITERATIONS: usize = 100;
const DEFAULT_NEWTON_STEP_TOLERANCE: f64 = 1e-7;
const DEFAULT_NEWTON_MAX_ITERATIONS: usize = 50;
const DEFAULT_RESIDUAL_TOLERANCE: f64 = 1e-10;
const DEFAULT_DIAGNOSIS_TOLERANCE: f64 = 1e-8;

/// The diagnosis tests reachability only for modes with a real part above
/// `-CLEARLY_STABLE * max(||A||_F, 1)`: those below are stable whatever `B` reaches.
const CLEARLY_STABLE: f64 = 1e-9;

/// Settings of [`care`] and [`care_lyap`]; the defaults suit problems of any size.
#[derive(Debug, Clone, PartialEq)]
pub struct CareSettings {
    /// Relative asymmetry of `Q` and `R` (and of `W` for [`care_lyap`]) that is accepted
    /// (default 1e-10).
    pub symmetry_tolerance: f64,
    /// `Q - N R^-1 N'` may have eigenvalues down to `-psd_tolerance * max(||Q||_1, 1)`
    /// (default 1e-10).
    pub psd_tolerance: f64,
    /// Refuse an indefinite `Q - N R^-1 N'` (default true). Benchmark collections contain
    /// indefinite problems that still have a stabilizing solution; `false` admits them.
    pub require_psd_q: bool,
    /// Relative change of the sign iterate at which it has converged (default 1e-12).
    pub sign_tolerance: f64,
    /// On an ill-conditioned Hamiltonian rounding stops the sign iteration's quadratic
    /// convergence above `sign_tolerance`: a change below this (default 1e-6) that no
    /// longer falls fast ends it, and the Newton refinement takes over.
    pub sign_stall_tolerance: f64,
    /// Iteration limit of the sign function (default 100).
    pub sign_max_iterations: usize,
    /// A Newton step larger than this relative to `X` (default 1e-7) is followed by one
    /// more even when the residual is at rounding level: the error after a step of size
    /// `d` is of order `d^2`.
    pub newton_step_tolerance: f64,
    /// Limit of Newton-Kleinman refinement steps (default 50; a warm start may need them).
    pub newton_max_iterations: usize,
    /// Relative residual at or below which the result is `Converged` (default 1e-10).
    pub residual_tolerance: f64,
    /// Relative size below which the diagnosis of a failed solve calls a mode unreachable
    /// (the smallest singular value of `[A - lambda I, B]` against `||A||_F`) or a
    /// Hamiltonian eigenvalue imaginary (its real part against `||H||_F`) (default 1e-8).
    pub diagnosis_tolerance: f64,
    /// Which kernels solve (default [`Kernel::Auto`]; with `Direct` the Newton steps and
    /// the closed-loop covariance of [`care_lyap`] are solved by the direct Kronecker
    /// kernel where it certifies the closed loop stable, without a Schur form).
    pub kernel: Kernel,
    /// A stabilizing guess of `X` (for instance the solution of a nearby problem), refined
    /// by Newton-Kleinman alone, which is several times faster than the sign function. A
    /// guess that does not stabilize is ignored (default none).
    pub warm_start: Option<DMatrix<f64>>,
}

impl Default for CareSettings {
    fn default() -> Self {
        Self {
            symmetry_tolerance: DEFAULT_SYMMETRY_TOLERANCE,
            psd_tolerance: DEFAULT_PSD_TOLERANCE,
            require_psd_q: true,
            sign_tolerance: DEFAULT_SIGN_TOLERANCE,
            sign_stall_tolerance: DEFAULT_SIGN_STALL_TOLERANCE,
            sign_max_iterations: DEFAULT_SIGN_MAX_ITERATIONS,
            newton_step_tolerance: DEFAULT_NEWTON_STEP_TOLERANCE,
            newton_max_iterations: DEFAULT_NEWTON_MAX_ITERATIONS,
            residual_tolerance: DEFAULT_RESIDUAL_TOLERANCE,
            diagnosis_tolerance: DEFAULT_DIAGNOSIS_TOLERANCE,
            kernel: Kernel::Auto,
            warm_start: None,
        }
    }
}

/// What a Riccati solve did and how good its answer is.
#[derive(Debug, Clone, PartialEq)]
pub struct CareReport {
    /// `Converged` when the relative residual is at most the settings' tolerance;
    /// otherwise `MaxIterations` when the sign iteration or the refinement was ended by
    /// its limit, else `Inaccurate`.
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
    /// The eigenvalues of `A - B K`, all with negative real parts; empty when
    /// [`Kernel::Direct`] certified the closed loop stable without a Schur form.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    pub report: CareReport,
}

/// Solves the CARE for the stabilizing `X`. `n` is the cross term (`None`: zero); the
/// kernel and a warm start are fields of `settings`.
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
    settings: &CareSettings,
) -> Result<Care, SolverError> {
    let warm_start = settings.warm_start.as_ref();
    let (nx, nu) = validate(a, b, q, r, n, warm_start, settings)?;
    dispatch!(settings.kernel, nx, nu, |D, M| {
        solve::<D, M>(
            a,
            b,
            q,
            r,
            n,
            None,
            warm_start,
            settings,
            &mut Workspace::new(),
        )
        .map(|(sol, _)| sol)
    })
}

/// The Riccati solution and the stationary covariance of its optimal closed loop,
///
/// ```text
/// (A - B K) P + P (A - B K)' + W = 0,
/// ```
///
/// the pair the equivalent-linearization loop needs at every pass: one real Schur form of
/// the closed loop serves the Newton step's convergence test, the closed-loop eigenvalues
/// and the covariance; with [`Kernel::Direct`] the covariance comes from the direct
/// kernel, whose certificate replaces the Schur form. `W` is checked as
/// [`lyap`](crate::lyap()) checks it, with the tolerances of `settings`.
///
/// # Errors
///
/// As [`care`], and as [`lyap`](crate::lyap()) for `W` (shape, finiteness, symmetry).
pub fn care_lyap(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    w: &DMatrix<f64>,
    settings: &CareSettings,
) -> Result<(Care, Lyap), SolverError> {
    care_lyap_in(a, b, q, r, n, w, settings, &mut Workspace::new())
}

/// [`care_lyap`] on a [`Workspace`] kept from earlier solves of nearby problems (with
/// [`Kernel::Direct`]: the Newton steps and the covariance refine on its factors where
/// they are near, and it keeps the last factors made).
///
/// # Errors
///
/// As [`care_lyap`].
#[allow(clippy::too_many_arguments)]
pub fn care_lyap_in(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    w: &DMatrix<f64>,
    settings: &CareSettings,
    workspace: &mut Workspace,
) -> Result<(Care, Lyap), SolverError> {
    let warm_start = settings.warm_start.as_ref();
    care_lyap_from(a, b, q, r, n, w, warm_start, settings, workspace)
}

/// [`care_lyap_in`] from the guess `warm_start` in place of
/// [`CareSettings::warm_start`] (which is then not read): what an iteration that solves a
/// sequence of nearby problems calls, without a copy of the guess into its settings.
///
/// # Errors
///
/// As [`care_lyap`], `warm_start` checked as [`CareSettings::warm_start`] is.
#[allow(clippy::too_many_arguments)]
pub fn care_lyap_from(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    w: &DMatrix<f64>,
    warm_start: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    workspace: &mut Workspace,
) -> Result<(Care, Lyap), SolverError> {
    let nx = check::square("A", a)?;
    check::shape("W", w, nx, nx)?;
    check::finite("W", w)?;
    check::symmetric("W", w, settings.symmetry_tolerance)?;
    let (nx, nu) = validate(a, b, q, r, n, warm_start, settings)?;
    let (sol, cov) = dispatch!(settings.kernel, nx, nu, |D, M| {
        solve::<D, M>(a, b, q, r, n, Some(w), warm_start, settings, workspace)?
    });
    Ok((sol, cov.expect("W was given")))
}

/// Checks the settings and the shapes, finiteness and symmetry of the data and of the
/// guess `warm_start`; returns the numbers of states and inputs.
fn validate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    warm_start: Option<&DMatrix<f64>>,
    settings: &CareSettings,
) -> Result<(usize, usize), SolverError> {
    for (name, value) in [
        ("symmetry_tolerance", settings.symmetry_tolerance),
        ("psd_tolerance", settings.psd_tolerance),
        ("sign_tolerance", settings.sign_tolerance),
        ("sign_stall_tolerance", settings.sign_stall_tolerance),
        ("newton_step_tolerance", settings.newton_step_tolerance),
        ("residual_tolerance", settings.residual_tolerance),
        ("diagnosis_tolerance", settings.diagnosis_tolerance),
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
    if let Some(x0) = warm_start {
        check::shape("initial X", x0, nx, nx)?;
        check::finite("initial X", x0)?;
    }
    check::symmetric("Q", q, settings.symmetry_tolerance)?;
    check::symmetric("R", r, settings.symmetry_tolerance)?;
    Ok((nx, nu))
}

/// The Riccati solve at the instantiation `D` (states), `M` (inputs) on validated data,
/// and with `w` the covariance of the closed loop on its Schur form.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn solve<D, M>(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    w: Option<&DMatrix<f64>>,
    warm_start: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    workspace: &mut Workspace,
) -> Result<(Care, Option<Lyap>), SolverError>
where
    D: Dim + DimAdd<D>,
    M: Dim,
    DefaultAllocator: riccati::Allocators<D, M>,
{
    let (d, m) = (D::from_usize(a.nrows()), M::from_usize(b.ncols()));
    let nf = match n {
        Some(n) => load::<D, M>(n),
        None => OMatrix::<f64, D, M>::zeros_generic(d, m),
    };
    let p = riccati::reduce(load(a), load(b), load(q), load(r), nf).ok_or_else(|| {
        SolverError::RNotPositiveDefinite {
            min_eigenvalue: min_symmetric_eigenvalue(r),
        }
    })?;
    // The reduction can overflow (R tiny against B or N): refused here rather than carried
    // into the sign function and the diagnosis as NaN.
    for (what, m) in [
        ("the reduced state matrix A - B R^-1 N'", &p.a),
        ("the reduced input weight B R^-1 B'", &p.g),
        ("the reduced state weight Q - N R^-1 N'", &p.q),
    ] {
        if !kernel::all_finite(m) {
            return Err(SolverError::Overflow { what });
        }
    }
    if settings.require_psd_q {
        check_psd(&p.q, settings.psd_tolerance * kernel::norm1(q).max(1.0))?;
    }
    let kernel_settings = riccati::Settings {
        sign: sign::Settings {
            tolerance: settings.sign_tolerance,
            stall_tolerance: settings.sign_stall_tolerance,
            max_iterations: settings.sign_max_iterations,
        },
        newton: newton::Settings {
            step_tolerance: settings.newton_step_tolerance,
            residual_tolerance: settings.residual_tolerance,
            max_iterations: settings.newton_max_iterations,
            direct: settings.kernel == Kernel::Direct,
        },
        residual_tolerance: settings.residual_tolerance,
    };
    let warm = warm_start.map(load::<D, D>);
    let wf = w.map(load::<D, D>);
    let sol = riccati::solve(
        &p,
        warm,
        wf.as_ref(),
        &kernel_settings,
        &mut workspace.factors,
    )
    .map_err(|failure| match failure {
        Failure::Overflow(what) => SolverError::Overflow { what },
        Failure::SchurNotConverged => SolverError::SchurNotConverged { n: a.nrows() },
        Failure::NotStabilizing { residual } => {
            diagnose(&p, b, residual, settings.diagnosis_tolerance)
        }
    })?;
    let care = Care {
        x: store(&sol.x),
        k: store(&sol.k),
        closed_loop_eigenvalues: match &sol.certificate {
            Certificate::Schur(s) => s.eigenvalues.iter().copied().collect(),
            Certificate::Covariance(..) => Vec::new(),
        },
        report: CareReport {
            status: Status::of(sol.residual, settings.residual_tolerance, sol.limited),
            residual: sol.residual,
            iterations: sol.sign_iterations + sol.newton_iterations,
            sign_iterations: sol.sign_iterations,
            newton_iterations: sol.newton_iterations,
            scaled: sol.scaled,
        },
    };
    let cov = match (wf, &sol.certificate) {
        // The direct kernel solved it, and so certified the closed loop stable.
        (Some(_), Certificate::Covariance(p, residual)) => Some(Lyap {
            p: store(p),
            eigenvalues: Vec::new(),
            report: LyapReport {
                status: Status::Converged,
                residual: *residual,
                iterations: 0,
            },
        }),
        (Some(wf), Certificate::Schur(schur)) => {
            let lyap_settings = LyapSettings {
                require_stable: true,
                symmetry_tolerance: settings.symmetry_tolerance,
                residual_tolerance: settings.residual_tolerance,
                kernel: settings.kernel,
                ..LyapSettings::default()
            };
            Some(lyap::on_schur(schur, &sol.closed, &wf, &lyap_settings)?)
        }
        (None, _) => None,
    };
    Ok((care, cov))
}

/// Names the reason a stabilizing solution was not found: an unstabilizable mode (PBH
/// test), an eigenvalue of the Hamiltonian on the imaginary axis, or neither.
fn diagnose<D: Dim, M: Dim>(
    p: &Reduced<D, M>,
    b: &DMatrix<f64>,
    residual: f64,
    tolerance: f64,
) -> SolverError
where
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    let (a, g, q) = (store(&p.a), store(&p.g), store(&p.q));
    let n = a.nrows();
    let a_norm = a.norm().max(f64::MIN_POSITIVE);
    // The open-loop A of the reduced problem has the same uncontrollable modes as A.
    // Reachability does not depend on the scale of B, so B is scaled to the norm of A
    // first: otherwise a mode far larger than B would look unreachable.
    let b_norm = b.norm();
    let b = if b_norm > 0.0 {
        b * (a_norm / b_norm)
    } else {
        b.clone()
    };
    if let Some(schur) = Schur::new(&a) {
        let ab_norm = a_norm;
        for l in &schur.eigenvalues {
            if l.re < -CLEARLY_STABLE * a_norm.max(1.0) {
                continue;
            }
            let mut m = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
            for c in 0..n {
                for r in 0..n {
                    m[(r, c)] = Complex::new(a[(r, c)], 0.0);
                }
                m[(c, c)] -= l;
            }
            for c in 0..b.ncols() {
                for r in 0..n {
                    m[(r, n + c)] = Complex::new(b[(r, c)], 0.0);
                }
            }
            // An SVD that does not converge within its limit (or of a matrix whose entries
            // left the numbers) cannot tell whether the mode is reachable: the mode is left
            // undecided, and the diagnosis may end NotFound. The unordered SVD: sorting
            // panics on a NaN singular value.
            if !m.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
                continue;
            }
            let Some(svd) =
                m.try_svd_unordered(false, false, f64::EPSILON, sweep_limit(n + b.ncols()))
            else {
                continue;
            };
            if !svd.singular_values.iter().all(|s| s.is_finite()) {
                continue;
            }
            let smin = svd
                .singular_values
                .iter()
                .fold(f64::INFINITY, |acc, s| acc.min(*s));
            if smin <= tolerance * ab_norm {
                return SolverError::NoStabilizingSolution {
                    cause: NoStabilizingCause::Unstabilizable { re: l.re, im: l.im },
                };
            }
        }
    }
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    if let Some(schur) = Schur::new(&h) {
        let h_norm = h.norm().max(f64::MIN_POSITIVE);
        if let Some(l) = schur
            .eigenvalues
            .iter()
            .min_by(|x, y| x.re.abs().total_cmp(&y.re.abs()))
        {
            if l.re.abs() <= tolerance * h_norm {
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
fn check_psd<D: Dim>(m: &kernel::Square<D>, tol: f64) -> Result<(), SolverError>
where
    DefaultAllocator: Allocator<D, D>,
{
    // A Cholesky factorization of the shifted matrix settles the common case cheaply.
    if positive_definite_shifted(m, tol) {
        return Ok(());
    }
    let min_eigenvalue = min_symmetric_eigenvalue(&store(m));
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
    kernel::symmetrize(&mut s);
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
