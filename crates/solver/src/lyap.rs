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

use nalgebra::{Complex, DMatrix};

use crate::check;
use crate::direct;
use crate::fixed;
use crate::SolverError;

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The solution satisfies the equation to the requested accuracy.
    Converged,
    /// A solution was found, but its residual is above the accuracy the settings ask for.
    Inaccurate,
    /// An iteration stopped at its limit before converging.
    MaxIterations,
}

/// Which implementation a solve runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Kernel {
    /// The fixed-size path (stack arrays, no allocation) when the order is that of the
    /// quarter car (n = 6), the general one otherwise or whenever the fixed-size path
    /// cannot finish cleanly (default).
    #[default]
    Auto,
    /// Always the general, dynamic-size path (`DMatrix`).
    Dynamic,
    /// For orders up to 6, a direct solve of the symmetric Kronecker form without a Schur
    /// form, its stability certified by Lyapunov's theorem; states driven by nothing else
    /// (a row of `A` zero off the diagonal) are eliminated first. No eigenvalues are
    /// computed ([`Lyap::eigenvalues`] is empty). Whenever it cannot certify its answer,
    /// `Auto` decides, so what it refuses is refused with `Auto`'s error; it solves some
    /// extremely scaled stable problems (entries near the limits of the numbers) that the
    /// Schur path refuses. Only [`lyap`] and its variants take it; for the Riccati solvers
    /// it means `Auto`.
    Direct,
}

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

/// Settings of [`lyap_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct LyapSettings {
    /// Refuse an `A` with an eigenvalue whose real part is >= 0 as `NotStable`, also when
    /// a computed real part is negative but the operator is singular within rounding (a
    /// marginal eigenvalue), (default true). With
    /// `false`, any `A` whose operator is non-singular is accepted.
    pub require_stable: bool,
    /// Relative asymmetry of `W` that is accepted (default 1e-10).
    pub symmetry_tolerance: f64,
    /// Relative residual above which the status is `Inaccurate` (default 1e-10).
    pub residual_tolerance: f64,
}

impl Default for LyapSettings {
    fn default() -> Self {
        Self {
            require_stable: true,
            symmetry_tolerance: 1e-10,
            residual_tolerance: 1e-10,
        }
    }
}

/// Solves `A P + P A' + W = 0` for a stable `A` and symmetric `W`.
///
/// # Errors
///
/// Dimension mismatch, non-finite or non-symmetric `W`, `A` not stable, a singular
/// operator (eigenvalues with `lambda_i + lambda_j = 0`), or a Schur decomposition that
/// did not converge.
pub fn lyap(a: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<Lyap, SolverError> {
    lyap_with(a, w, &LyapSettings::default())
}

/// [`lyap`] with explicit settings.
///
/// # Errors
///
/// As [`lyap`]; with `require_stable = false` an unstable `A` is accepted.
pub fn lyap_with(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
) -> Result<Lyap, SolverError> {
    lyap_with_kernel(a, w, settings, Kernel::Auto)
}

/// [`lyap_with`] on a chosen [`Kernel`]: `Kernel::Dynamic` always takes the general path,
/// which the fixed-size path is checked and benchmarked against.
///
/// # Errors
///
/// As [`lyap_with`].
pub fn lyap_with_kernel(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
    kernel: Kernel,
) -> Result<Lyap, SolverError> {
    check::positive_setting("symmetry_tolerance", settings.symmetry_tolerance)?;
    check::positive_setting("residual_tolerance", settings.residual_tolerance)?;
    let n = check::square("A", a)?;
    check::shape("W", w, n, n)?;
    check::finite("A", a)?;
    check::finite("W", w)?;
    check::symmetric("W", w, settings.symmetry_tolerance)?;
    if kernel == Kernel::Direct && settings.require_stable && n <= direct::MAX_ORDER {
        if let Some(sol) = lyap_direct(a, w, settings.residual_tolerance) {
            return Ok(sol);
        }
    }
    if kernel != Kernel::Dynamic && n == fixed::ORDER {
        if let Some(sol) = lyap_fixed::<{ fixed::ORDER }>(a, w, settings) {
            return Ok(sol);
        }
    }
    let schur = RealSchur::new(a)?;
    if settings.require_stable {
        if let Some(l) = schur
            .eigenvalues
            .iter()
            .find(|l| l.re >= 0.0 || l.re.is_nan())
        {
            return Err(SolverError::NotStable { re: l.re, im: l.im });
        }
    }
    let p = match schur.solve_lyapunov(w) {
        // Every computed real part is negative, yet a pair sums to zero within rounding:
        // a marginal eigenvalue whose real part came out slightly negative. For a stable
        // `A` that is the diagnosis, not a singular operator.
        Err(SolverError::SingularLyapunov { .. }) if settings.require_stable => {
            let l = schur
                .eigenvalues
                .iter()
                .max_by(|x, y| x.re.total_cmp(&y.re))
                .copied()
                .unwrap_or_default();
            return Err(SolverError::NotStable { re: l.re, im: l.im });
        }
        other => other?,
    };
    check::no_overflow("the Lyapunov solution P", &p)?;
    // Extremely scaled data can make the residual's norms overflow; report that as an
    // infinitely poor (Inaccurate) residual rather than a NaN.
    let residual = Some(relative_residual(a, &p, w))
        .filter(|r| !r.is_nan())
        .unwrap_or(f64::INFINITY);
    let status = if residual <= settings.residual_tolerance {
        Status::Converged
    } else {
        Status::Inaccurate
    };
    Ok(Lyap {
        p,
        eigenvalues: schur.eigenvalues,
        report: LyapReport {
            status,
            residual,
            iterations: schur.sweeps,
        },
    })
}

/// [`Kernel::Direct`]: `A` padded to order `direct::MAX_ORDER` with decoupled stable
/// states (which the kernel eliminates first and which have no covariance with the rest).
fn lyap_direct(a: &DMatrix<f64>, w: &DMatrix<f64>, residual_tolerance: f64) -> Option<Lyap> {
    const N: usize = direct::MAX_ORDER;
    let n = a.nrows();
    let mut af = [[0.0; N]; N];
    let mut wf = [[0.0; N]; N];
    for r in 0..N {
        for c in 0..N {
            if r < n && c < n {
                af[r][c] = a[(r, c)];
                wf[r][c] = w[(r, c)];
            }
        }
        if r >= n {
            af[r][r] = -1.0;
        }
    }
    let (p, padded_residual) = direct::lyap(&af, &wf, residual_tolerance)?;
    let pd = DMatrix::from_fn(n, n, |r, c| p[r][c]);
    // The padding changes the residual's normalization, not the equation: the kernel's
    // check was on the padded one, so the order-n residual is checked again.
    let residual = if n == N {
        padded_residual
    } else {
        let w_sym = DMatrix::from_fn(n, n, |r, c| if r <= c { w[(r, c)] } else { w[(c, r)] });
        relative_residual(a, &pd, &w_sym)
    };
    if residual.is_nan() || residual > residual_tolerance {
        return None;
    }
    Some(Lyap {
        p: pd,
        eigenvalues: Vec::new(),
        report: LyapReport {
            status: Status::Converged,
            residual,
            iterations: 0,
        },
    })
}

/// The fixed-size path of [`lyap_with`]; `None` leaves the decision (an unstable `A`, a
/// singular operator, overflow) to the general path.
fn lyap_fixed<const N: usize>(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    settings: &LyapSettings,
) -> Option<Lyap> {
    let af = fixed::load::<N>(a);
    let schur = fixed::Schur::new(&af)?;
    if settings.require_stable && !schur.all_below(0.0) {
        return None;
    }
    solve_on_schur(&schur, &af, w, settings.residual_tolerance)
}

/// `A P + P A' + W = 0` on a fixed-size Schur form of `A` (`af`), with its report; `None`
/// for a singular operator or a residual that is not finite.
pub(crate) fn solve_on_schur<const N: usize>(
    schur: &fixed::Schur<N>,
    af: &fixed::Mat<N>,
    w: &DMatrix<f64>,
    residual_tolerance: f64,
) -> Option<Lyap> {
    let wf = fixed::load::<N>(w);
    let p = schur.solve_lyapunov(&wf)?;
    let residual = fixed::lyap_relative_residual(af, &p, &wf);
    if !residual.is_finite() {
        return None;
    }
    Some(Lyap {
        p: fixed::store(&p),
        eigenvalues: schur.eigenvalues.to_vec(),
        report: LyapReport {
            status: if residual <= residual_tolerance {
                Status::Converged
            } else {
                Status::Inaccurate
            },
            residual,
            iterations: schur.sweeps,
        },
    })
}

/// `||A P + P A' + W||_F / (2 ||A||_F ||P||_F + ||W||_F)`.
pub fn relative_residual(a: &DMatrix<f64>, p: &DMatrix<f64>, w: &DMatrix<f64>) -> f64 {
    let ap = a * p;
    let res = &ap + ap.transpose() + w;
    let norm = |m: &DMatrix<f64>| check::frobenius(m.iter().copied());
    let scale = 2.0 * norm(a) * norm(p) + norm(w);
    if scale == 0.0 {
        0.0
    } else {
        norm(&res) / scale
    }
}

/// A real Schur decomposition `A = U T U'` with its eigenvalues and diagonal blocks.
pub(crate) struct RealSchur {
    pub(crate) u: DMatrix<f64>,
    pub(crate) t: DMatrix<f64>,
    /// Start index and size (1 or 2) of each diagonal block of `T`.
    blocks: Vec<(usize, usize)>,
    pub(crate) eigenvalues: Vec<Complex<f64>>,
    sweeps: usize,
}

impl RealSchur {
    pub(crate) fn new(a: &DMatrix<f64>) -> Result<Self, SolverError> {
        let n = a.nrows();
        let (u, t, sweeps) =
            crate::schur::real_schur(a).ok_or(SolverError::SchurNotConverged { n })?;
        // nalgebra's Hessenberg reduction squares entries: above about 1e154 its reflectors
        // overflow, and the form would carry NaN into eigenvalues and solutions. (T is formed
        // from U, so a NaN in U shows in T.)
        check::no_overflow("the real Schur form", &t)?;
        let mut blocks = Vec::with_capacity(n);
        let mut eigenvalues = Vec::with_capacity(n);
        let mut i = 0;
        while i < n {
            if i + 1 < n && t[(i + 1, i)] != 0.0 {
                let (p, q, r, s) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
                eigenvalues.extend(crate::schur::block_eigenvalues(p, q, r, s));
                blocks.push((i, 2));
                i += 2;
            } else {
                eigenvalues.push(Complex::new(t[(i, i)], 0.0));
                blocks.push((i, 1));
                i += 1;
            }
        }
        Ok(Self {
            u,
            t,
            blocks,
            eigenvalues,
            sweeps,
        })
    }

    /// Solves `A P + P A' + W = 0` by back substitution on `T Y + Y T' = -U' W U`.
    pub(crate) fn solve_lyapunov(&self, w: &DMatrix<f64>) -> Result<DMatrix<f64>, SolverError> {
        let n = self.t.nrows();
        let c = self.u.transpose() * w * &self.u;
        let t = &self.t;
        let mut y = DMatrix::<f64>::zeros(n, n);
        let scale = t.amax().max(f64::MIN_POSITIVE);
        for (bj, &(j0, q)) in self.blocks.iter().enumerate().rev() {
            for &(i0, p) in self.blocks.iter().take(bj + 1).rev() {
                let mut rhs = [0.0_f64; 4];
                for b in 0..q {
                    for a in 0..p {
                        let (ra, cb) = (i0 + a, j0 + b);
                        let mut s = -c[(ra, cb)];
                        for k in (i0 + p)..n {
                            s -= t[(ra, k)] * y[(k, cb)];
                        }
                        for l in (j0 + q)..n {
                            s -= y[(ra, l)] * t[(cb, l)];
                        }
                        rhs[a + p * b] = s;
                    }
                }
                let mut m = [[0.0_f64; 4]; 4];
                for b in 0..q {
                    for a in 0..p {
                        let row = a + p * b;
                        for cc in 0..p {
                            m[row][cc + p * b] += t[(i0 + a, i0 + cc)];
                        }
                        for d in 0..q {
                            m[row][a + p * d] += t[(j0 + b, j0 + d)];
                        }
                    }
                }
                let sol = solve_small(&mut m, &mut rhs, p * q, scale).ok_or_else(|| {
                    // Name the pair of the two blocks' eigenvalues that (nearly) sums to
                    // zero, not merely the first eigenvalue of each block.
                    let (li, lj) = (i0..i0 + p)
                        .flat_map(|x| (j0..j0 + q).map(move |y| (x, y)))
                        .map(|(x, y)| (self.eigenvalues[x], self.eigenvalues[y]))
                        .min_by(|a, b| (a.0 + a.1).norm().total_cmp(&(b.0 + b.1).norm()))
                        .unwrap_or((self.eigenvalues[i0], self.eigenvalues[j0]));
                    SolverError::SingularLyapunov {
                        re_i: li.re,
                        im_i: li.im,
                        re_j: lj.re,
                        im_j: lj.im,
                    }
                })?;
                for b in 0..q {
                    for a in 0..p {
                        let v = sol[a + p * b];
                        y[(i0 + a, j0 + b)] = v;
                        y[(j0 + b, i0 + a)] = v;
                    }
                }
            }
        }
        let mut p = &self.u * y * self.u.transpose();
        check::symmetrize(&mut p);
        Ok(p)
    }
}

/// Gaussian elimination with partial pivoting on a system of order `k <= 4`; `None` when a
/// pivot is negligible against `scale` (a singular operator).
pub(crate) fn solve_small(
    m: &mut [[f64; 4]; 4],
    rhs: &mut [f64; 4],
    k: usize,
    scale: f64,
) -> Option<[f64; 4]> {
    let tiny = scale * f64::EPSILON * 8.0;
    for col in 0..k {
        let piv = (col..k).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if m[piv][col].abs() <= tiny {
            return None;
        }
        m.swap(col, piv);
        rhs.swap(col, piv);
        for row in (col + 1)..k {
            let f = m[row][col] / m[col][col];
            if f != 0.0 {
                for cc in col..k {
                    m[row][cc] -= f * m[col][cc];
                }
                rhs[row] -= f * rhs[col];
            }
        }
    }
    let mut x = [0.0_f64; 4];
    for row in (0..k).rev() {
        let mut s = rhs[row];
        for cc in (row + 1)..k {
            s -= m[row][cc] * x[cc];
        }
        x[row] = s / m[row][row];
    }
    Some(x)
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
    let norm = check::norm1(a) * h.abs();
    let doublings = if norm > 1.0 {
        (norm.log2().ceil() as i32).min(1000)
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
    check::symmetrize(&mut wd);
    for _ in 0..doublings {
        wd = &phi * &wd * phi.transpose() + &wd;
        check::symmetrize(&mut wd);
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
    let tol = LyapSettings::default().symmetry_tolerance;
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
            let reuse = matches!(&cached, Some((hc, _, _)) if (hc - h).abs() <= 1e-12 * h);
            if !reuse {
                let (phi, wd) = van_loan(a, w, h);
                cached = Some((h, phi, wd));
            }
            let (_, phi, wd) = cached.as_ref().expect("set just above");
            p = phi * &p * phi.transpose() + wd;
            check::symmetrize(&mut p);
            check::no_overflow("the transient covariance P(t)", &p)?;
        }
        out.push(p.clone());
        t_prev = t;
    }
    Ok(out)
}
