//! The continuous-time Lyapunov equation `A P + P A' + W = 0` and its transient form
//! `P'(t) = A P + P A' + W`.
//!
//! Sign convention: ridelab writes the covariance equation of `x' = A x + w` with
//! `E[w w'] = W delta`, so `P` here is the stationary covariance. SciPy's
//! `solve_continuous_lyapunov(a, q)` solves `A X + X A^H = Q`, i.e. our `P` is SciPy's
//! solution for `q = -W`.
//!
//! ## Reference
//!
//! - R. H. Bartels and G. W. Stewart, "Solution of the matrix equation AX + XB = C",
//!   Comm. ACM 15(9), 1972 (real Schur form, back substitution over 1x1 and 2x2 blocks).
//! - C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC
//!   23(3), 1978 (the exact discretization used by the transient solution).

use crate::Workspace;
use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim};

use crate::check;
use crate::kernel::bartels_stewart::SingularPair;
use crate::kernel::schur::Schur;
use crate::kernel::{self, direct, dispatch, load, store, Kernel, Square};
use crate::{SolverError, Status};

/// The default of [`LyapSettings::symmetry_tolerance`] (and of the transient solver's
/// symmetry test).
const DEFAULT_SYMMETRY_TOLERANCE: f64 = 1e-10;

/// The default of [`LyapSettings::residual_tolerance`].
const DEFAULT_RESIDUAL_TOLERANCE: f64 = 1e-10;

/// Two steps of the transient grid within this relative distance share one
/// discretization.
const STEP_REUSE_TOLERANCE: f64 = 1e-12;

/// The discretization's substep is halved at most this many times.
const MAX_DOUBLINGS: i32 = 1000;

/// What a Lyapunov solve did and how good its answer is.
#[derive(Debug, Clone, PartialEq)]
pub struct LyapReport {
    /// `Converged`, or `Inaccurate` when the residual is above the settings' tolerance.
    pub status: Status,
    /// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)`.
    pub residual: f64,
    /// QR sweeps of the Schur decomposition (the method is otherwise direct).
    pub iterations: usize,
}

/// The solution of `A P + P A' + W = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lyap {
    /// The symmetric solution.
    pub p: DMatrix<f64>,
    /// The eigenvalues of `A`, from its real Schur form; empty when [`Kernel::Direct`]
    /// solved without one.
    pub eigenvalues: Vec<Complex<f64>>,
    pub report: LyapReport,
}

/// Settings of [`lyap`].
#[derive(Debug, Clone, PartialEq)]
pub struct LyapSettings {
    /// Refuse an `A` with an eigenvalue whose real part is >= 0 as `NotStable`, also when
    /// a computed real part is negative but the operator is singular within rounding (a
    /// marginal eigenvalue), (default true). With
    /// `false`, any `A` whose operator is non-singular is accepted.
    pub require_stable: bool,
    /// Relative asymmetry of `W` that is accepted (default
    /// [`DEFAULT_SYMMETRY_TOLERANCE`]).
    pub symmetry_tolerance: f64,
    /// Relative residual above which the status is `Inaccurate` (default
    /// [`DEFAULT_RESIDUAL_TOLERANCE`]).
    pub residual_tolerance: f64,
    /// Which kernel solves (default [`Kernel::Auto`]).
    pub kernel: Kernel,
    /// The condition estimate `||Q||_F ||A||_F` of the Lyapunov operator above which
    /// [`Kernel::Direct`] leaves the solve to the Schur path (default 1e10: an eigenvalue
    /// within about 1e-10 relative of the imaginary axis).
    pub direct_condition_limit: f64,
}

impl Default for LyapSettings {
    fn default() -> Self {
        Self {
            require_stable: true,
            symmetry_tolerance: DEFAULT_SYMMETRY_TOLERANCE,
            residual_tolerance: DEFAULT_RESIDUAL_TOLERANCE,
            kernel: Kernel::Auto,
            direct_condition_limit: direct::CONDITION_LIMIT,
        }
    }
}

/// Solves `A P + P A' + W = 0` for a stable `A` (or, with `require_stable = false`, any
/// `A` whose operator is regular) and a symmetric `W`, on the kernel `settings.kernel`.
///
/// # Errors
///
/// Dimension mismatch, non-finite or non-symmetric `W`, `A` not stable, a singular
/// operator (eigenvalues with `lambda_i + lambda_j = 0`), a Schur decomposition that
/// did not converge, or a solution that overflows.
pub fn lyap(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
) -> Result<Lyap, SolverError> {
    lyap_in(a, w, settings, &mut Workspace::new())
}

/// [`lyap`] on a [`Workspace`] kept from earlier solves of nearby equations (with
/// [`Kernel::Direct`]: refined on its factors where they are near; it keeps the last
/// factors made).
///
/// # Errors
///
/// As [`lyap`].
pub fn lyap_in(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
    workspace: &mut Workspace,
) -> Result<Lyap, SolverError> {
    check::positive_setting("symmetry_tolerance", settings.symmetry_tolerance)?;
    check::positive_setting("residual_tolerance", settings.residual_tolerance)?;
    check::positive_setting("direct_condition_limit", settings.direct_condition_limit)?;
    let n = check::square("A", a)?;
    check::shape("W", w, n, n)?;
    check::finite("A", a)?;
    check::finite("W", w)?;
    check::symmetric("W", w, settings.symmetry_tolerance)?;
    if settings.kernel == Kernel::Direct && settings.require_stable && n <= direct::MAX_ORDER {
        if let Some(sol) = lyap_direct(a, w, settings, workspace) {
            return Ok(sol);
        }
    }
    dispatch!(settings.kernel, n, |D| lyap_schur::<D>(a, w, settings))
}

/// The Schur path of [`lyap`] at the instantiation `D`.
fn lyap_schur<D: Dim>(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
) -> Result<Lyap, SolverError>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let af = load::<D, D>(a);
    let schur = Schur::new(&af).ok_or(SolverError::SchurNotConverged { n: a.nrows() })?;
    on_schur(&schur, &af, &load::<D, D>(w), settings)
}

/// `A P + P A' + W = 0` on a Schur form of `A` (`af`), with its report: the decisions of
/// [`lyap`] after the decomposition (stability, a singular operator, overflow, the
/// residual and its status).
pub(crate) fn on_schur<D: Dim>(
    schur: &Schur<D>,
    af: &Square<D>,
    wf: &Square<D>,
    settings: &LyapSettings,
) -> Result<Lyap, SolverError>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    // The Hessenberg reduction squares entries: above about 1e154 its reflectors overflow,
    // and the form would carry NaN into eigenvalues and solutions. (T is formed from U, so
    // a NaN in U shows in T.)
    if !kernel::all_finite(&schur.t) {
        return Err(SolverError::Overflow {
            what: "the real Schur form",
        });
    }
    if settings.require_stable {
        if let Some(l) = schur.first_at_or_above(0.0) {
            return Err(SolverError::NotStable { re: l.re, im: l.im });
        }
    }
    let pf = match schur.solve_lyapunov(wf) {
        Ok(p) => p,
        // Every computed real part is negative, yet a pair sums to zero within rounding:
        // a marginal eigenvalue whose real part came out slightly negative. For a stable
        // `A` that is the diagnosis, not a singular operator.
        Err(_) if settings.require_stable => {
            let l = schur
                .eigenvalues
                .iter()
                .max_by(|x, y| x.re.total_cmp(&y.re))
                .copied()
                .unwrap_or_default();
            return Err(SolverError::NotStable { re: l.re, im: l.im });
        }
        Err(SingularPair(li, lj)) => {
            return Err(SolverError::SingularLyapunov {
                re_i: li.re,
                im_i: li.im,
                re_j: lj.re,
                im_j: lj.im,
            })
        }
    };
    let p = store(&pf);
    check::no_overflow("the Lyapunov solution P", &p)?;
    // Extremely scaled data can make the residual's norms overflow; report that as an
    // infinitely poor (Inaccurate) residual rather than a NaN.
    let residual = Some(kernel::bartels_stewart::relative_residual(af, &pf, wf))
        .filter(|r| !r.is_nan())
        .unwrap_or(f64::INFINITY);
    Ok(Lyap {
        p,
        eigenvalues: schur.eigenvalues.iter().copied().collect(),
        report: LyapReport {
            status: Status::of(residual, settings.residual_tolerance, false),
            residual,
            iterations: schur.sweeps,
        },
    })
}

/// [`Kernel::Direct`]: the kernel at order `direct::MAX_ORDER` ([`direct::solve`]).
fn lyap_direct(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
    workspace: &mut Workspace,
) -> Option<Lyap> {
    let (p, residual) = direct::solve(
        a,
        w,
        false,
        Some(settings.residual_tolerance),
        settings.direct_condition_limit,
        Some(&mut workspace.factors),
    )?;
    let residual = residual?;
    Some(Lyap {
        p,
        eigenvalues: Vec::new(),
        report: LyapReport {
            status: Status::Converged,
            residual,
            iterations: 0,
        },
    })
}

/// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)`.
pub fn relative_residual(a: &DMatrix<f64>, p: &DMatrix<f64>, w: &DMatrix<f64>) -> f64 {
    kernel::bartels_stewart::relative_residual(a, p, w)
}

/// The exact discretization of `x' = A x + w` over one step `h` (Van Loan 1978):
/// `Phi = exp(A h)` and `W_d = int_0^h exp(A s) W exp(A' s) ds`, so that
/// `P(t + h) = Phi P(t) Phi' + W_d`.
///
/// Van Loan's block exponential contains `exp(-A h)`, which overflows (or cancels
/// catastrophically) once `||A|| h` is large for a stable `A`; it is therefore applied to a
/// substep `h / 2^s` with `||A|| h / 2^s <= 1`, and the step is doubled `s` times with
/// `Phi(2 t) = Phi(t)^2`, `W_d(2 t) = Phi(t) W_d(t) Phi(t)' + W_d(t)`.
///
/// # Errors
///
/// `DimensionMismatch` for a non-square `A` or a `W` of another order, `NonFinite` for
/// non-finite entries, `InvalidSetting` for a step `h` that is not finite and >= 0,
/// `Overflow` when `Phi` or `W_d` leaves the floating-point range (a long step of an
/// unstable system).
pub fn discretize(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    h: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), SolverError> {
    let n = check::square("A", a)?;
    check::shape("W", w, n, n)?;
    check::finite("A", a)?;
    check::finite("W", w)?;
    if !(h.is_finite() && h >= 0.0) {
        return Err(SolverError::InvalidSetting {
            name: "h",
            value: h,
            expected: "a finite step >= 0",
        });
    }
    let (phi, wd) = van_loan(a, w, h);
    check::no_overflow("the discretized transition matrix Phi", &phi)?;
    check::no_overflow("the discretized noise covariance W_d", &wd)?;
    Ok((phi, wd))
}

/// [`discretize`] on validated input.
fn van_loan(a: &DMatrix<f64>, w: &DMatrix<f64>, h: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let norm = kernel::norm1(a) * h.abs();
    let doublings = if norm > 1.0 {
        (norm.log2().ceil() as i32).min(MAX_DOUBLINGS)
    } else {
        0
    };
    let h0 = h / 2f64.powi(doublings);
    let mut c = DMatrix::<f64>::zeros(2 * n, 2 * n);
    c.view_mut((0, 0), (n, n)).copy_from(&(-a * h0));
    c.view_mut((0, n), (n, n)).copy_from(&(w * h0));
    c.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * h0));
    let e = c.exp();
    let mut phi = e.view((n, n), (n, n)).transpose();
    let mut wd = &phi * e.view((0, n), (n, n));
    kernel::symmetrize(&mut wd);
    for _ in 0..doublings {
        wd = &phi * &wd * phi.transpose() + &wd;
        kernel::symmetrize(&mut wd);
        phi = &phi * &phi;
    }
    (phi, wd)
}

/// The transient covariance `P(t)` of `P' = A P + P A' + W` from `P(0) = p0`, at each time of
/// the non-decreasing grid `times` (>= 0). Exact for a time-invariant `A` (stable or not):
/// each step applies the Van Loan discretization, recomputed only when the step changes.
///
/// # Errors
///
/// Dimension mismatch, non-finite or non-symmetric input, or a time grid that is negative,
/// non-finite or decreasing.
pub fn lyap_transient(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    p0: &DMatrix<f64>,
    times: &[f64],
) -> Result<Vec<DMatrix<f64>>, SolverError> {
    let n = check::square("A", a)?;
    check::shape("W", w, n, n)?;
    check::shape("P0", p0, n, n)?;
    check::finite("A", a)?;
    check::finite("W", w)?;
    check::finite("P0", p0)?;
    let tol = DEFAULT_SYMMETRY_TOLERANCE;
    check::symmetric("W", w, tol)?;
    check::symmetric("P0", p0, tol)?;
    let mut out = Vec::with_capacity(times.len());
    let mut p = p0.clone();
    let mut t_prev = 0.0_f64;
    let mut cached: Option<(f64, DMatrix<f64>, DMatrix<f64>)> = None;
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() || t < t_prev {
            return Err(SolverError::InvalidTimeGrid {
                reason: format!(
                    "times[{i}] = {t} must be finite, >= 0 and >= the previous time {t_prev}"
                ),
            });
        }
        let h = t - t_prev;
        if h > 0.0 {
            let reuse =
                matches!(&cached, Some((hc, _, _)) if (hc - h).abs() <= STEP_REUSE_TOLERANCE * h);
            if !reuse {
                let (phi, wd) = van_loan(a, w, h);
                cached = Some((h, phi, wd));
            }
            let (_, phi, wd) = cached.as_ref().expect("set just above");
            p = phi * &p * phi.transpose() + wd;
            kernel::symmetrize(&mut p);
            check::no_overflow("the transient covariance P(t)", &p)?;
        }
        out.push(p.clone());
        t_prev = t;
    }
    Ok(out)
}
