//! Newton-Kleinman refinement of a stabilizing `X` for the Riccati equation without cross
//! term, `A_r'X + X A_r - X G X + Q_r = 0`: each step solves the Lyapunov equation
//! `(A - B K)' D + D (A - B K) + Res(X) = 0` on a Schur form of the closed loop and takes
//! the step `t D` that minimizes the next residual exactly.
//!
//! ## Reference
//!
//! - D. L. Kleinman, "On an iterative technique for Riccati equation computations", IEEE
//!   TAC 13(1), 1968.
//! - P. Benner and R. Byers, "An exact line search method for solving generalized
//!   continuous-time algebraic Riccati equations", IEEE TAC 43(1), 1998.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use super::schur::Schur;
use super::{direct, dot, gauss_solve, mul, norm1, norm_fro, symmetrize, Square};

/// The refinement stops at a relative residual at or below this many rounding units, once
/// the last step was small too (see [`Settings::step_tolerance`]).
const RESIDUAL_FLOOR_ULPS: f64 = 4.0;

/// A guess whose closed loop has an eigenvalue with a real part above this fraction of the
/// loop's norm is clearly unstable, not near the stabilizing solution; one within rounding
/// of the imaginary axis still refines.
const UNSTABLE_AXIS: f64 = 1e-6;

/// A step that reduces the residual by less than this factor is slow; after
/// [`SLOW_AFTER_STEPS`] steps, a slow step to within the residual tolerance ends the
/// refinement (rounding, not the method, limits it then).
const SLOW_RATIO: f64 = 0.5;
const SLOW_AFTER_STEPS: usize = 3;

/// Newton iterations of the line search, and the step change at which it stops.
const LINE_SEARCH_ITERATIONS: usize = 30;
const LINE_SEARCH_TOLERANCE: f64 = 1e-14;

/// The line search's step lies in `[0, LINE_SEARCH_MAX]` (Benner & Byers).
const LINE_SEARCH_MAX: f64 = 2.0;

/// What the refinement stops at.
pub(crate) struct Settings {
    /// A step larger than this (relative to `X`) is followed by one more, even when the
    /// residual is already at rounding level: Newton converges quadratically, so the
    /// error after a step of relative size `d` is of order `d^2`, and the CAREX residual,
    /// dominated by `||G|| ||X||^2`, can be at rounding level while `X` is still wrong in
    /// its 9th digit.
    pub(crate) step_tolerance: f64,
    /// The relative residual at which a slow refinement may stop.
    pub(crate) residual_tolerance: f64,
    pub(crate) max_iterations: usize,
    /// Solve each step's Lyapunov equation, and at the solution the covariance of the
    /// closed loop (when a noise intensity is given), by the direct kernel where it
    /// certifies the closed loop stable (orders up to 6); on a Schur form otherwise.
    pub(crate) direct: bool,
}

/// The condition limit of the direct kernel's solves in the refinement (the default of
/// `LyapSettings::direct_condition_limit`).
const DIRECT_CONDITION_LIMIT: f64 = direct::CONDITION_LIMIT;

/// The Riccati equation without cross term, `A'X + XA - XGX + Q = 0`, with the original
/// data of the problem it was reduced from.
///
/// The closed loop is formed from the original data as `A - B K(X)`,
/// `K(X) = R^-1 (B'X + N')`, exactly as the reported gain is computed, not as `A_r - G X`:
/// the two are equal in exact arithmetic, but their roundings differ where
/// `A - B R^-1 N'` cancels, and the Schur form at the solution must be that of the
/// reported closed loop, whose covariance it gives.
pub(crate) struct Reduced<D: Dim, M: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    pub(crate) a: Square<D>,
    pub(crate) g: Square<D>,
    /// `R^-1 B'`, of which `G = B R^-1 B'`.
    pub(crate) rinv_bt: OMatrix<f64, M, D>,
    pub(crate) q: Square<D>,
    /// The original `A`, `B`, `N` (zero without a cross term) and `R`.
    pub(crate) a0: Square<D>,
    pub(crate) b: OMatrix<f64, D, M>,
    pub(crate) n: OMatrix<f64, D, M>,
    pub(crate) r: OMatrix<f64, M, M>,
    /// `||Q||_1`, `||A||_1` and `||G||_1` of the reduced problem, which every relative
    /// residual takes ([`Self::scale`]).
    pub(crate) norms: [f64; 3],
}

impl<D: Dim, M: Dim> Reduced<D, M>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    /// `Y G Y` as `(Y B) (R^-1 B' Y)`: `O(n^2 m)` operations rather than `O(n^3)` for `m`
    /// inputs. Zero entries of `B` and `R^-1 B'` add nothing (as in [`mul`]).
    pub(crate) fn sandwich(&self, y: &Square<D>) -> Square<D> {
        let (d, m) = self.b.shape_generic();
        let n = y.nrows();
        let mut yb = OMatrix::<f64, D, M>::zeros_generic(d, m);
        let mut bty = OMatrix::<f64, M, D>::zeros_generic(m, d);
        for k in 0..self.b.ncols() {
            for l in 0..n {
                let (b, rb) = (self.b[(l, k)], self.rinv_bt[(k, l)]);
                for i in 0..n {
                    if b != 0.0 {
                        yb[(i, k)] += y[(i, l)] * b;
                    }
                    if rb != 0.0 {
                        bty[(k, i)] += rb * y[(l, i)];
                    }
                }
            }
        }
        Square::<D>::from_fn_generic(d, d, |i, j| {
            let mut s = yb[(i, 0)] * bty[(0, j)];
            for k in 1..self.b.ncols() {
                s += yb[(i, k)] * bty[(k, j)];
            }
            s
        })
    }

    /// `A'X + XA - XGX + Q`, symmetrized.
    pub(crate) fn residual(&self, x: &Square<D>) -> Square<D> {
        let xa = mul(x, &self.a);
        let xgx = self.sandwich(x);
        let d = x.shape_generic().0;
        let mut res = Square::<D>::from_fn_generic(d, d, |r, c| {
            xa[(r, c)] + xa[(c, r)] - xgx[(r, c)] + self.q[(r, c)]
        });
        symmetrize(&mut res);
        res
    }

    /// The denominator of [`Self::relative_residual`].
    fn scale(&self, x: &Square<D>) -> f64 {
        let nx = norm1(x);
        let [q, a, g] = self.norms;
        q + 2.0 * a * nx + g * nx * nx
    }

    /// `||Res||_1 / (||Q||_1 + 2 ||A||_1 ||X||_1 + ||G||_1 ||X||_1^2)` (the CAREX measure).
    pub(crate) fn relative_residual(&self, x: &Square<D>) -> f64 {
        self.relative_residual_of(x, norm1(&self.residual(x)))
    }

    /// [`Self::relative_residual`] from `||Res(x)||_1`.
    pub(crate) fn relative_residual_of(&self, x: &Square<D>, res: f64) -> f64 {
        let scale = self.scale(x);
        let relative = if scale == 0.0 { res } else { res / scale };
        // Extremely scaled data (a control weight of 1e-180) can make both norms overflow:
        // an infinitely poor residual, not a NaN.
        if relative.is_nan() {
            f64::INFINITY
        } else {
            relative
        }
    }

    /// The gain `K(X) = R^-1 (B'X + N')`.
    pub(crate) fn gain(&self, x: &Square<D>) -> OMatrix<f64, M, D> {
        let (d, m) = self.b.shape_generic();
        let mut k = OMatrix::<f64, M, D>::from_fn_generic(m, d, |i, c| {
            let mut s = self.n[(c, i)];
            for r in 0..x.nrows() {
                s += self.b[(r, i)] * x[(r, c)];
            }
            s
        });
        let mut r = self.r.clone();
        // R was found positive definite; only an exactly zero pivot could stop this.
        gauss_solve(&mut r, &mut k, 0.0);
        k
    }

    /// `A - B K`, the closed loop of a gain.
    pub(crate) fn closed_with(&self, k: &OMatrix<f64, M, D>) -> Square<D> {
        let d = self.a0.shape_generic().0;
        Square::<D>::from_fn_generic(d, d, |r, c| {
            let mut s = self.b[(r, 0)] * k[(0, c)];
            for i in 1..self.b.ncols() {
                s += self.b[(r, i)] * k[(i, c)];
            }
            self.a0[(r, c)] - s
        })
    }

    /// `A - B K(X)`, the closed loop of the Newton step.
    fn closed(&self, x: &Square<D>) -> Square<D> {
        self.closed_with(&self.gain(x))
    }
}

/// A refined solution: `X`, the Newton steps taken, whether the iteration limit ended
/// them, the Riccati residual `Res(X)`, and the Schur form of the closed loop
/// `A - B K(X)` at the returned `X` when the last step left one that is still valid, or
/// (direct kernel) the covariance of that closed loop with its relative residual, which
/// certifies it stable.
pub(crate) struct Refined<D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    pub(crate) x: Square<D>,
    pub(crate) steps: usize,
    pub(crate) limited: bool,
    pub(crate) residual: Square<D>,
    /// Boxed: it is rarely there on the direct kernel's path, and the struct moves.
    pub(crate) closed: Option<Box<Schur<D>>>,
    pub(crate) covariance: Option<(Square<D>, f64)>,
}

/// Newton-Kleinman with exact line search from a stabilizing `x` (`warm`: a caller's guess
/// rather than the sign function's solution, which gets at least one step: it is not
/// trusted to be accurate for its small residual alone); `None` when `x` does not
/// stabilize or a Schur form or Lyapunov solve fails. With [`Settings::direct`] and a
/// noise intensity `w`, the covariance of the closed loop at the solution is solved too.
pub(crate) fn refine<D: Dim, M: Dim>(
    p: &Reduced<D, M>,
    mut x: Square<D>,
    settings: &Settings,
    warm: bool,
    w: Option<&Square<D>>,
    factors: &mut direct::Factors,
) -> Option<Refined<D>>
where
    DefaultAllocator:
        Allocator<D, D> + Allocator<D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M>,
{
    let mut res = p.residual(&x);
    let mut res_norm = norm_fro(&res);
    let mut steps = 0;
    let floor = RESIDUAL_FLOOR_ULPS * f64::EPSILON;
    let mut current: Option<Box<Schur<D>>> = None;
    let mut covariance = None;
    let mut last_step = if warm { f64::INFINITY } else { 0.0 };
    let mut limited = true;
    // The direct kernel's answer to `A P + P A' + W = 0` (of `A'` when `transposed`, a
    // Newton step, whose accuracy the Riccati residual checks: its own residual is not
    // formed).
    // Every solve after the first refines on the factors of an earlier one where it can:
    // the closed loops of the steps differ by the steps.
    let mut direct = |a: &Square<D>, w: &Square<D>, transposed: bool| {
        let tolerance = (!transposed).then_some(settings.residual_tolerance);
        direct::solve(
            a,
            w,
            transposed,
            tolerance,
            DIRECT_CONDITION_LIMIT,
            Some(&mut *factors),
        )
    };
    // The Schur form of the closed loop, if it is not clearly unstable.
    let schur_of = |closed: &Square<D>| -> Option<Option<Box<Schur<D>>>> {
        let schur = Box::new(Schur::new(closed)?);
        let axis = UNSTABLE_AXIS * norm_fro(closed);
        Some(schur.all_below(axis).then_some(schur))
    };
    while steps < settings.max_iterations {
        let closed = p.closed(&x);
        let scale = p.scale(&x);
        let rel = if scale == 0.0 {
            norm1(&res)
        } else {
            norm1(&res) / scale
        };
        let converged = rel <= floor && last_step <= settings.step_tolerance;
        // The step's Lyapunov equation (A - B K)' D + D (A - B K) + Res(X) = 0 by the
        // direct kernel, which certifies the closed loop stable; at the solution, its
        // covariance.
        let solved = if !settings.direct {
            None
        } else if converged {
            w.and_then(|w| direct(&closed, w, false))
                .and_then(|(p, r)| Some((None, Some((p, r?)))))
        } else {
            direct(&closed, &res, true).map(|(d, _)| (Some(d), None))
        };
        let delta = match solved {
            Some((_, Some(c))) => {
                covariance = Some(c);
                limited = false;
                break;
            }
            Some((delta, None)) => delta.expect("a step"),
            None => {
                let schur = schur_of(&closed)??;
                if converged {
                    current = Some(schur);
                    limited = false;
                    break;
                }
                // On the Schur form of the transpose; the closed loop's own form is kept
                // for its covariance.
                let delta = schur.transposed().solve_lyapunov(&res).ok()?;
                current = Some(schur);
                delta
            }
        };
        let v = p.sandwich(&delta);
        let t =
            line_search_coefficients(norm_fro(&res).powi(2), dot(&res, &v), norm_fro(&v).powi(2));
        let mut x_new = x.clone();
        for r in 0..x.nrows() {
            for c in 0..x.ncols() {
                x_new[(r, c)] += t * delta[(r, c)];
            }
        }
        symmetrize(&mut x_new);
        let res_new = p.residual(&x_new);
        let new_norm = norm_fro(&res_new);
        if new_norm.is_nan() || new_norm >= res_norm {
            limited = false;
            break;
        }
        current = None;
        steps += 1;
        let slow = new_norm > SLOW_RATIO * res_norm;
        last_step = t * norm_fro(&delta) / norm_fro(&x_new).max(f64::MIN_POSITIVE);
        x = x_new;
        res = res_new;
        res_norm = new_norm;
        if slow
            && steps > SLOW_AFTER_STEPS
            && p.relative_residual(&x) <= settings.residual_tolerance
        {
            limited = false;
            break;
        }
    }
    Some(Refined {
        x,
        steps,
        limited,
        residual: res,
        closed: current,
        covariance,
    })
}

/// The step `t` in `[0, 2]` minimizing `||(1 - t) R - t^2 V||_F` (Benner & Byers 1998),
/// from `alpha = ||R||_F^2`, `beta = <R, V>` and `gamma = ||V||_F^2`.
fn line_search_coefficients(alpha: f64, beta: f64, gamma: f64) -> f64 {
    let f = |t: f64| alpha * (1.0 - t).powi(2) - 2.0 * beta * (1.0 - t) * t * t + gamma * t.powi(4);
    let df = |t: f64| {
        -2.0 * alpha * (1.0 - t) - 2.0 * beta * (2.0 * t - 3.0 * t * t) + 4.0 * gamma * t.powi(3)
    };
    let ddf = |t: f64| 2.0 * alpha - 2.0 * beta * (2.0 - 6.0 * t) + 12.0 * gamma * t * t;
    let mut t = 1.0_f64;
    for _ in 0..LINE_SEARCH_ITERATIONS {
        let h = ddf(t);
        if h.is_nan() || h <= 0.0 {
            break;
        }
        let step = df(t) / h;
        t = (t - step).clamp(0.0, LINE_SEARCH_MAX);
        if step.abs() < LINE_SEARCH_TOLERANCE {
            break;
        }
    }
    [t, 1.0, LINE_SEARCH_MAX, 0.5]
        .into_iter()
        .filter(|t| *t > 0.0)
        .min_by(|x, y| f(*x).total_cmp(&f(*y)))
        .unwrap_or(1.0)
}
