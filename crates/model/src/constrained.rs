//! Variance-constrained optimal control (docs/model.md section 7): minimize
//! `rho1 E[y1''^2] + rho4 E[u^2]` over stabilizing state feedback subject to
//! `E[q^2] <= s^2`, `E[(y2 - h)^2] <= t^2` and optionally `E[u^2] <= u_max^2`, by duality.
//!
//! For a fixed equivalent-linear system the problem is convex in the covariance form and
//! strong duality holds: the Lagrangian with multipliers `l = (l2, l3, lu) >= 0` is the LQR
//! performance index with `rho2 = l2`, `rho3 = l3`, `rho4 + lu`, so the dual function
//! `g(l) = min_K L(K, l)` is one Riccati solve and one Lyapunov solve, its gradient is the
//! constraint violation `E_K*(l)[.] - limit^2` (Danskin), and it is concave. The maximizer
//! is found as the root of the KKT system: for the active limits, `E_i(l) = limit_i^2`,
//! solved by Newton's method in `ln l` (the variances fall by decades as the multipliers
//! grow by decades, so the system is nearly linear there) with a finite-difference
//! Jacobian and a backtracking step on the residual norm. A violated limit joins the
//! active set at the multiplier that meets it with the others held (the dual function's
//! maximum along that multiplier: a one-dimensional root, bracketed in decades). A
//! multiplier heading for zero leaves it only when its limit holds with that multiplier
//! zero (and that design exists): ln l cannot reach zero, and as a weight stops mattering
//! its column of the Jacobian vanishes into rounding and spoils the other multipliers'
//! steps; the test makes each such change a step up the dual function. When Newton's method
//! stalls all the same, sweeps of coordinate ascent (each multiplier in turn set to the
//! dual function's maximum along it, globally convergent on the concave dual) bring the
//! multipliers near the maximizer and its active set, and Newton's method starts again
//! from there. Any KKT point of the concave dual is its maximizer, and the search returns
//! only KKT points.
//!
//! **rho4 = 0.** The objective is then the RMS acceleration alone, and the design without a
//! stroke weight does not exist: cheap control cancels the suspension force and leaves the
//! body floating (a double integrator no noise-free weight observes), so the Riccati
//! equation has no stabilizing solution at `l2 = 0`. The search treats a design that fails
//! as a point it does not step to, and never drops a multiplier to such a point; a start
//! without a design (all multipliers zero) is moved to every limit at its scale.
//!
//! The equivalent-linearization iteration ([`crate::evaluate_constrained`]) runs this once
//! per pass, warm-started from the previous pass's multipliers (the `sdp` method from the
//! SDP's, as its polish).

use crate::ModelError;

/// How each pass of [`crate::evaluate_constrained`] finds the constrained optimum of its
/// equivalent-linear system. Both solve the same convex problem and agree to the
/// solvers' accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// The multipliers by Newton's method on the KKT system, the controller the LQR
    /// design at those weights (this module).
    #[default]
    Dual,
    /// The LMI form in `P` and `Y = K P`, solved by Clarabel's PSD cone (`sdp.rs`); the
    /// multipliers are its dual variables. Each pass's solution is polished to the KKT
    /// point near it, which is kept only when the SDP's own design agrees with it to the
    /// SDP's accuracy (`sdp.rs`: polish and check).
    Sdp,
}

/// The limits, as RMS values in SI units; `None` is no limit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// RMS suspension stroke `sqrt(E[q^2])`, m.
    pub stroke: Option<f64>,
    /// RMS tyre deflection `sqrt(E[(y2 - h)^2])`, m.
    pub tyre_deflection: Option<f64>,
    /// RMS control force `sqrt(E[u^2])`, N.
    pub control_force: Option<f64>,
}

/// The output names of the limited metrics, in the order of [`Limits::values`].
pub const LIMITED: [&str; 3] = ["rms_stroke", "rms_tyre_deflection", "rms_control_force"];

impl Limits {
    /// The limits in the order of [`LIMITED`].
    pub fn values(&self) -> [Option<f64>; 3] {
        [self.stroke, self.tyre_deflection, self.control_force]
    }

    /// Sets the limit of the metric `name` (one of [`LIMITED`]); `Err` names what is wrong.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ModelError> {
        if !(value.is_finite() && value > 0.0) {
            return Err(ModelError::InvalidLimit {
                name: name.to_string(),
                value,
                expected: "a finite RMS value > 0 in SI units",
            });
        }
        let slot = match name {
            "rms_stroke" => &mut self.stroke,
            "rms_tyre_deflection" => &mut self.tyre_deflection,
            "rms_control_force" => &mut self.control_force,
            _ => {
                return Err(ModelError::InvalidLimit {
                    name: name.to_string(),
                    value,
                    expected: "a limit on rms_stroke, rms_tyre_deflection or \
                               rms_control_force",
                })
            }
        };
        *slot = Some(value);
        Ok(())
    }

    /// Whether no limit is set.
    pub fn is_empty(&self) -> bool {
        self.values().iter().all(Option::is_none)
    }
}

/// The multipliers of the limits: the weights of the LQR design that is the constrained
/// optimum (`rho2`, `rho3`, and `rho_u` added to `rho4`); zero for a limit that is not
/// active or not set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Multipliers {
    pub rho2: f64,
    pub rho3: f64,
    pub rho_u: f64,
}

impl Multipliers {
    pub(crate) fn as_array(self) -> [f64; 3] {
        [self.rho2, self.rho3, self.rho_u]
    }

    pub(crate) fn from_array(l: [f64; 3]) -> Self {
        Self {
            rho2: l[0],
            rho3: l[1],
            rho_u: l[2],
        }
    }
}

/// A multiplier below this fraction of its scale barely moves the design: with its limit
/// met, it is tested for leaving the active set at every Newton iteration.
pub const INACTIVE_BELOW: f64 = 1e-9;

/// A multiplier that falls below this fraction of its scale with its limit met is tested
/// for leaving the active set; a failed test is repeated at each further factor of
/// [`DROP_TEST_STEP`] down to [`INACTIVE_BELOW`].
const DROP_TEST_BELOW: f64 = 1e-3;
const DROP_TEST_STEP: f64 = 1e-3;

/// A multiplier above this multiple of its scale means the limit cannot be met: the design
/// would need an unbounded weight on it.
const INFEASIBLE_ABOVE: f64 = 1e12;

/// The KKT residual (relative, `|E_i / limit_i^2 - 1|`) at which Newton's method stops.
pub const TOLERANCE: f64 = 1e-11;

/// A Newton's method that stalls (no step reduces the residual) below this residual has
/// reached the variances' rounding level, and its multipliers are accepted: on slow roads
/// (V = 5 m/s) the Riccati and Lyapunov solutions carry relative errors of about 1e-11.
pub const ROUNDING: f64 = 1e-9;

/// Newton iterations of one active set, and changes of the active set (each Newton stall
/// followed by sweeps of coordinate ascent counts as one).
const NEWTON_LIMIT: usize = 60;
const ACTIVE_SET_CHANGES: usize = 12;

/// The coordinate maximization of [`Search::line`]: its step in `ln l` while bracketing (a
/// decade), its iteration limit, and its tolerance on `|ln(E_i / limit_i^2)|` for a limit
/// joining the active set and within the sweeps of coordinate ascent, which stop at a KKT
/// residual of [`SWEEP_TOLERANCE`] or after [`SWEEPS`] sweeps (Newton's method then takes
/// over).
const DECADE: f64 = std::f64::consts::LN_10;
const LINE_LIMIT: usize = 60;
const ENTER_TOLERANCE: f64 = 1e-2;
const LINE_TOLERANCE: f64 = 1e-3;
const SWEEP_TOLERANCE: f64 = 1e-2;
const SWEEPS: usize = 50;

/// Relative step in `ln l` of the finite-difference Jacobian.
const JACOBIAN_STEP: f64 = 1e-5;

/// The variances of the three limited quantities for multipliers `l`: `[E[q^2],
/// E[(y2 - h)^2], E[u^2]]` of the LQR design with those weights.
pub(crate) type Oracle<'a> = dyn FnMut(Multipliers) -> Result<[f64; 3], ModelError> + 'a;

/// Why the multipliers could not be found.
#[derive(Debug)]
pub(crate) enum DualFailure {
    /// The named limits cannot all be met (the multipliers grow without bound).
    Infeasible(Vec<usize>),
    /// A design at some multipliers failed.
    Model(ModelError),
    /// Newton's method did not reach the tolerance.
    NotConverged { residual: f64 },
}

impl From<ModelError> for DualFailure {
    fn from(e: ModelError) -> Self {
        Self::Model(e)
    }
}

/// How a coordinate maximization ([`Search::line`]) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Line {
    Done,
    /// The limit is violated even at [`INFEASIBLE_ABOVE`] times its scale.
    Unbounded,
}

/// How Newton's method on one active set ended.
#[derive(Debug)]
enum Newton {
    /// The active limits are met with equality to [`TOLERANCE`].
    Converged,
    /// A multiplier heading for zero was set to zero: its limit holds without it (tested:
    /// it holds at the multipliers with that one zero).
    Dropped,
    /// No step reduced the residual (or the Jacobian was singular, or the iteration limit
    /// was reached), with this residual.
    Stalled(f64),
    /// The multipliers of these violated limits grow without bound.
    Unbounded(Vec<usize>),
}

/// How Newton's method ends where no step helps: at a residual below [`ROUNDING`], converged.
fn stalled(residual: f64) -> Newton {
    if residual <= ROUNDING {
        Newton::Converged
    } else {
        Newton::Stalled(residual)
    }
}

/// The search of [`solve`]: the targets (limits squared), the scales, and the oracle.
struct Search<'o, 'a> {
    target: [f64; 3],
    scale: [f64; 3],
    oracle: &'o mut Oracle<'a>,
}

impl Search<'_, '_> {
    fn eval(&mut self, l: [f64; 3]) -> Result<[f64; 3], ModelError> {
        (self.oracle)(Multipliers::from_array(l))
    }

    /// The KKT residual of the active limits, `ln(E_i / limit_i^2)`.
    fn residual(&self, active: &[usize], e: &[f64; 3]) -> Vec<f64> {
        active
            .iter()
            .map(|&i| (e[i] / self.target[i]).ln())
            .collect()
    }

    /// Whether multiplier `i` can leave the active set at `l`: its limit holds at `l` with
    /// `l_i = 0` (and that design exists: with `rho4 = 0` a design whose stroke weight is
    /// zero does not). The dual function is concave, so its slope in `l_i`, `E_i -
    /// limit_i^2`, is non-positive on all of `[0, l_i]`: zero is the best `l_i` for the
    /// others' current values. On success `l` and `e` are the dropped point.
    fn try_drop(&mut self, i: usize, l: &mut [f64; 3], e: &mut [f64; 3]) -> bool {
        let mut trial = *l;
        trial[i] = 0.0;
        match self.eval(trial) {
            Ok(et) if et[i] <= self.target[i] => {
                *l = trial;
                *e = et;
                true
            }
            _ => false,
        }
    }

    /// Newton's method in `ln l` on `ln E_i = ln limit_i^2` for `i` in `active` (the other
    /// multipliers held), from `l` with variances `e`; both are left at the last accepted
    /// point. With `drops`, a multiplier that falls towards zero with its limit met is
    /// tested for leaving the set ([`Search::try_drop`]).
    fn newton(
        &mut self,
        active: &[usize],
        l: &mut [f64; 3],
        e: &mut [f64; 3],
        drops: bool,
    ) -> Result<Newton, ModelError> {
        let norm = |r: &[f64]| r.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let k = active.len();
        let mut r = self.residual(active, e);
        let mut test_below = [DROP_TEST_BELOW; 3];
        for iteration in 0.. {
            if norm(&r) <= TOLERANCE {
                return Ok(Newton::Converged);
            }
            if iteration >= NEWTON_LIMIT {
                return Ok(stalled(norm(&r)));
            }
            // Jacobian of ln E_active with respect to ln l_active, by forward differences
            // (backward where the forward point has no design).
            let mut jac = vec![0.0; k * k];
            for (c, &j) in active.iter().enumerate() {
                let mut column = None;
                for h in [JACOBIAN_STEP, -JACOBIAN_STEP] {
                    let mut lp = *l;
                    lp[j] *= h.exp();
                    if let Ok(ep) = self.eval(lp) {
                        column = Some((self.residual(active, &ep), h));
                        break;
                    }
                }
                let Some((rp, h)) = column else {
                    return Ok(stalled(norm(&r)));
                };
                for row in 0..k {
                    jac[row * k + c] = (rp[row] - r[row]) / h;
                }
            }
            let Some(step) = solve_dense(&jac, &r, k) else {
                return Ok(stalled(norm(&r)));
            };
            // Backtracking on the residual norm, from the full Newton step (capped at a
            // factor of e^4 per iteration in each multiplier).
            let cap = step.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let mut t = if cap > 4.0 { 4.0 / cap } else { 1.0 };
            let mut accepted = false;
            for _ in 0..30 {
                let mut lt = *l;
                for (c, &j) in active.iter().enumerate() {
                    lt[j] = l[j] * (-t * step[c]).exp();
                }
                // A design that fails at a trial point: a shorter step.
                if let Ok(et) = self.eval(lt) {
                    let rt = self.residual(active, &et);
                    if norm(&rt) < norm(&r) || norm(&rt) <= TOLERANCE {
                        *l = lt;
                        *e = et;
                        r = rt;
                        accepted = true;
                        break;
                    }
                }
                t *= 0.5;
            }
            if !accepted {
                return Ok(stalled(norm(&r)));
            }
            let unbounded: Vec<usize> = active
                .iter()
                .copied()
                .filter(|&i| l[i] > INFEASIBLE_ABOVE * self.scale[i] && e[i] > self.target[i])
                .collect();
            if !unbounded.is_empty() {
                return Ok(Newton::Unbounded(unbounded));
            }
            // A multiplier heading for zero with its limit met: ln l cannot reach zero, and
            // as its weight stops mattering its column of the Jacobian vanishes and
            // spoils the steps of the others. Test whether it can leave.
            if drops && k > 1 {
                for &i in active {
                    let low = l[i] / self.scale[i];
                    if low < test_below[i] && e[i] < self.target[i] {
                        if self.try_drop(i, l, e) {
                            return Ok(Newton::Dropped);
                        }
                        test_below[i] = (low * DROP_TEST_STEP).max(INACTIVE_BELOW);
                    }
                }
            }
        }
        unreachable!("the loop returns")
    }

    /// The dual function's maximum along multiplier `i`, the others held; `l` and `e` are
    /// left there. The dual function is concave, so its slope in `l_i`, `E_i - limit_i^2`,
    /// falls as `l_i` grows: the maximum is zero if the limit holds at `l_i = 0` (and that
    /// design exists), and otherwise the root of `ln(E_i / limit_i^2)` in `ln l_i`, found
    /// to `tolerance` by bracketing in decades and the Illinois variant of regula falsi.
    /// A design that fails counts as violating the limit (with `rho4 = 0`, a stroke weight
    /// too small for a design to exist). `Unbounded` when even [`INFEASIBLE_ABOVE`] times
    /// the scale leaves the limit violated.
    fn line(
        &mut self,
        i: usize,
        l: &mut [f64; 3],
        e: &mut [f64; 3],
        tolerance: f64,
    ) -> Result<Line, ModelError> {
        let target = self.target[i];
        let slope = |e: &[f64; 3]| (e[i] / target).ln();
        if slope(e) <= 0.0 && (l[i] == 0.0 || self.try_drop(i, l, e)) {
            return Ok(Line::Done);
        }
        if l[i] > 0.0 && slope(e).abs() <= tolerance {
            return Ok(Line::Done);
        }
        let at = |u: f64, search: &mut Self| -> ([f64; 3], f64) {
            let mut trial = *l;
            trial[i] = u.exp();
            match search.eval(trial) {
                Ok(et) => (et, slope(&et)),
                Err(_) => ([f64::INFINITY; 3], f64::INFINITY),
            }
        };
        let floor = (INACTIVE_BELOW * self.scale[i]).ln();
        let ceiling = (INFEASIBLE_ABOVE * self.scale[i]).ln();
        let (mut u, (mut eu, mut pu)) = if l[i] > 0.0 {
            (l[i].ln(), (*e, slope(e)))
        } else {
            let u = self.scale[i].ln();
            (u, at(u, self))
        };
        // Bracket the root: `a` violates the limit (slope > 0), `b` meets it.
        let (mut a, mut pa, mut b, mut pb, mut eb);
        if pu > 0.0 {
            (a, pa) = (u, pu);
            let mut ea = eu;
            loop {
                u += DECADE;
                if u > ceiling {
                    l[i] = a.exp();
                    *e = ea;
                    return Ok(Line::Unbounded);
                }
                (eu, pu) = at(u, self);
                if pu <= 0.0 {
                    (b, pb, eb) = (u, pu, eu);
                    break;
                }
                (a, pa, ea) = (u, pu, eu);
            }
        } else {
            (b, pb, eb) = (u, pu, eu);
            loop {
                u -= DECADE;
                if u < floor {
                    // The limit holds at a negligible weight.
                    l[i] = b.exp();
                    *e = eb;
                    self.try_drop(i, l, e);
                    return Ok(Line::Done);
                }
                (eu, pu) = at(u, self);
                if pu > 0.0 {
                    (a, pa) = (u, pu);
                    break;
                }
                (b, pb, eb) = (u, pu, eu);
            }
        }
        // Illinois: regula falsi that halves the value at an end kept twice in a row.
        let mut kept = 0_i32;
        for _ in 0..LINE_LIMIT {
            if pb.abs() <= tolerance || b - a <= f64::EPSILON * b.abs().max(1.0) {
                break;
            }
            u = (a * pb - b * pa) / (pb - pa);
            // Bisection where a failed design (an infinite slope) or rounding leaves the
            // secant outside the bracket.
            if !(u > a.min(b) && u < a.max(b)) {
                u = 0.5 * (a + b);
            }
            (eu, pu) = at(u, self);
            if pu > 0.0 {
                (a, pa) = (u, pu);
                if kept > 0 {
                    pb *= 0.5;
                }
                kept = 1;
            } else {
                (b, pb, eb) = (u, pu, eu);
                if kept < 0 {
                    pa *= 0.5;
                }
                kept = -1;
            }
        }
        // The end that meets the limit.
        l[i] = b.exp();
        *e = eb;
        Ok(Line::Done)
    }

    /// Sweeps of coordinate ascent over the multipliers of `set` that are positive or whose
    /// limit is violated, until the KKT residual is below [`SWEEP_TOLERANCE`] or
    /// [`SWEEPS`] sweeps are done; `Unbounded` as [`Search::line`].
    fn sweeps(
        &mut self,
        set: &[usize],
        l: &mut [f64; 3],
        e: &mut [f64; 3],
    ) -> Result<Line, ModelError> {
        for _ in 0..SWEEPS {
            for &i in set {
                if (l[i] > 0.0 || e[i] > self.target[i])
                    && self.line(i, l, e, LINE_TOLERANCE)? == Line::Unbounded
                {
                    return Ok(Line::Unbounded);
                }
            }
            if self.kkt_residual(set, l, e) <= SWEEP_TOLERANCE {
                break;
            }
        }
        Ok(Line::Done)
    }

    /// The KKT residual: `|ln(E_i / limit_i^2)|` for a positive multiplier, the violation
    /// `ln(E_i / limit_i^2)` if positive for a zero one.
    fn kkt_residual(&self, set: &[usize], l: &[f64; 3], e: &[f64; 3]) -> f64 {
        set.iter()
            .map(|&i| {
                let r = (e[i] / self.target[i]).ln();
                if l[i] > 0.0 {
                    r.abs()
                } else {
                    r.max(0.0)
                }
            })
            .fold(0.0, f64::max)
    }

    /// Whether `l` (variances `e`) is a KKT point: the limits with a positive multiplier
    /// met with equality to [`ROUNDING`] (Newton's method aims at [`TOLERANCE`]), the
    /// others met.
    fn is_kkt(&self, set: &[usize], l: &[f64; 3], e: &[f64; 3]) -> bool {
        set.iter().all(|&i| {
            let ratio = e[i] / self.target[i];
            if l[i] > 0.0 {
                ratio.ln().abs() <= ROUNDING
            } else {
                ratio <= 1.0
            }
        })
    }
}

/// The multipliers of `limits` from `start` (the previous pass's, or zero), with `scale`
/// the natural size of each multiplier (the objective over the limit squared). The
/// variances at the result are returned with it.
///
/// The multipliers maximize the concave dual function over `l >= 0`, whose gradient is the
/// constraint violation; the maximizer is its KKT point, and any KKT point is the
/// maximizer. The search is an active-set method: Newton's method in `ln l` on the KKT
/// equations of the active limits; a multiplier heading for zero leaves the set when its
/// limit holds without it ([`Search::try_drop`]: a step that raises the dual function), a
/// violated limit joins it at the multiplier that meets it with the others held
/// ([`Search::line`]). When Newton's method stalls, sweeps of coordinate ascent (each
/// multiplier in turn set to the dual function's maximum along it, by [`Search::line`]:
/// globally convergent on the concave dual) bring the multipliers near the maximizer and
/// identify its active set, and Newton's method starts again from there. A design that
/// fails at some multipliers (with `rho4 = 0`, any design whose stroke weight is zero: its
/// cheap-control limit does not exist) is a point the search does not step to.
pub(crate) fn solve(
    limits: &Limits,
    scale: [f64; 3],
    start: Multipliers,
    oracle: &mut Oracle<'_>,
) -> Result<(Multipliers, [f64; 3]), DualFailure> {
    let lim = limits.values();
    let target: [f64; 3] = std::array::from_fn(|i| lim[i].map_or(f64::INFINITY, |v| v * v));
    let set: Vec<usize> = (0..3).filter(|&i| lim[i].is_some()).collect();
    let mut search = Search {
        target,
        scale,
        oracle,
    };
    let mut l = start.as_array();
    for i in 0..3 {
        if lim[i].is_none() {
            l[i] = 0.0;
        }
    }
    // No design at the start (with rho4 = 0, zero multipliers): every limit at its scale.
    let mut e = match search.eval(l) {
        Ok(e) => e,
        Err(err) => {
            if set.iter().all(|&i| l[i] >= scale[i]) {
                return Err(err.into());
            }
            for &i in &set {
                l[i] = l[i].max(scale[i]);
            }
            search.eval(l)?
        }
    };
    let mut residual = f64::INFINITY;
    for _ in 0..ACTIVE_SET_CHANGES {
        // The active set: limits with a positive multiplier, and violated ones.
        let active: Vec<usize> = set
            .iter()
            .copied()
            .filter(|&i| l[i] > 0.0 || e[i] > target[i])
            .collect();
        if active.is_empty() {
            return Ok((Multipliers::from_array(l), e));
        }
        // A violated limit joins at the multiplier that meets it with the others held.
        for &i in &active {
            if l[i] <= 0.0 && search.line(i, &mut l, &mut e, ENTER_TOLERANCE)? == Line::Unbounded {
                return Err(DualFailure::Infeasible(held(&set, &l, &e, &target)));
            }
        }
        let active: Vec<usize> = set.iter().copied().filter(|&i| l[i] > 0.0).collect();
        if active.is_empty() {
            continue;
        }
        match search.newton(&active, &mut l, &mut e, true)? {
            Newton::Converged if search.is_kkt(&set, &l, &e) => {
                return Ok((Multipliers::from_array(l), e));
            }
            // A violated limit joins the set.
            Newton::Converged | Newton::Dropped => {}
            Newton::Unbounded(which) => return Err(DualFailure::Infeasible(which)),
            Newton::Stalled(r) => {
                residual = r;
                if search.sweeps(&set, &mut l, &mut e)? == Line::Unbounded {
                    return Err(DualFailure::Infeasible(held(&set, &l, &e, &target)));
                }
            }
        }
    }
    // The limits still violated where the search ended are infeasible if even weights of
    // INFEASIBLE_ABOVE times their scale do not meet them; they conflict with the limits
    // whose multipliers are held there, and all are named.
    let violated: Vec<usize> = set.iter().copied().filter(|&i| e[i] > target[i]).collect();
    match confirm_unbounded(&mut search, &violated, l) {
        Some(_) if !violated.is_empty() => {
            Err(DualFailure::Infeasible(held(&set, &l, &e, &target)))
        }
        _ => Err(DualFailure::NotConverged { residual }),
    }
}

/// The limits of `set` with a positive multiplier or violated at `l` (variances `e`).
fn held(set: &[usize], l: &[f64; 3], e: &[f64; 3], target: &[f64; 3]) -> Vec<usize> {
    set.iter()
        .copied()
        .filter(|&i| l[i] > 0.0 || e[i] > target[i])
        .collect()
}

/// The limits of `which` that even weights of [`INFEASIBLE_ABOVE`] times their scale (the
/// others as in `l`) do not meet, or whose design fails there; `None` if they are all met.
fn confirm_unbounded(
    search: &mut Search<'_, '_>,
    which: &[usize],
    l: [f64; 3],
) -> Option<Vec<usize>> {
    let mut probe = l;
    for &i in which {
        probe[i] = probe[i].max(INFEASIBLE_ABOVE * search.scale[i]);
    }
    let unmet: Vec<usize> = match search.eval(probe) {
        Ok(ep) => which
            .iter()
            .copied()
            .filter(|&i| ep[i] > search.target[i])
            .collect(),
        Err(_) => which.to_vec(),
    };
    (!unmet.is_empty()).then_some(unmet)
}

/// `x` with `J x = r` for a dense `k x k` row-major `J` (Gaussian elimination with partial
/// pivoting); `None` when `J` is singular.
fn solve_dense(jac: &[f64], r: &[f64], k: usize) -> Option<Vec<f64>> {
    let mut a = jac.to_vec();
    let mut b = r.to_vec();
    for col in 0..k {
        let pivot =
            (col..k).max_by(|&x, &y| a[x * k + col].abs().total_cmp(&a[y * k + col].abs()))?;
        if a[pivot * k + col] == 0.0 || !a[pivot * k + col].is_finite() {
            return None;
        }
        if pivot != col {
            for c in 0..k {
                a.swap(pivot * k + c, col * k + c);
            }
            b.swap(pivot, col);
        }
        for row in (col + 1)..k {
            let f = a[row * k + col] / a[col * k + col];
            for c in col..k {
                a[row * k + c] -= f * a[col * k + c];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; k];
    for row in (0..k).rev() {
        let mut s = b[row];
        for c in (row + 1)..k {
            s -= a[row * k + c] * x[c];
        }
        x[row] = s / a[row * k + row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A separable model problem with a closed form: `E_i = c_i / (1 + l_i)`; the limit
    /// `E_i <= t_i` is met by `l_i = c_i / t_i - 1` when `c_i > t_i`, else `l_i = 0`.
    #[test]
    fn separable_multipliers_have_their_closed_form() {
        let c = [4e-6, 2e-6, 1e4];
        let mut oracle = |m: Multipliers| -> Result<[f64; 3], ModelError> {
            let l = m.as_array();
            Ok(std::array::from_fn(|i| c[i] / (1.0 + l[i])))
        };
        let limits = Limits {
            stroke: Some(1e-3),          // 1e-6 < 4e-6: active, l = 3
            tyre_deflection: Some(2e-3), // 4e-6 > 2e-6: inactive
            control_force: Some(50.0),   // 2500 < 1e4: active, l = 3
        };
        let (m, e) = solve(&limits, [1.0; 3], Multipliers::default(), &mut oracle).unwrap();
        assert!((m.rho2 - 3.0).abs() < 1e-9, "{m:?}");
        assert_eq!(m.rho3, 0.0);
        assert!((m.rho_u - 3.0).abs() < 1e-9, "{m:?}");
        assert!((e[0] / 1e-6 - 1.0).abs() < 1e-10);
    }

    /// The frontier's failure (docs/model.md section 7, rho4 = 0): the design at a zero
    /// first multiplier does not exist (cheap control), and the second limit is met with
    /// room to spare, so its multiplier must go to zero while the first stays positive.
    /// `E_0 = (1 + l_1 / (1 + l_1)) / sqrt(l_0)`, `E_1 = 0.5 / (1 + l_1) + 0.3`: with
    /// `E_1 <= 1` always, `l_1 = 0` and `l_0 = 1 / t_0^2`.
    #[test]
    fn a_multiplier_goes_to_zero_where_the_others_cannot() {
        let mut calls = 0;
        let mut oracle = |m: Multipliers| -> Result<[f64; 3], ModelError> {
            calls += 1;
            if m.rho2 <= 0.0 {
                return Err(ModelError::DualNotConverged {
                    iteration: 0,
                    residual: f64::INFINITY,
                });
            }
            // Rounded to 12 digits, as a Riccati design's variances are to about that: the
            // second limit's influence vanishes into the rounding as its multiplier falls.
            let round = |v: f64| format!("{v:.11e}").parse::<f64>().expect("a number");
            let coupling = 1.0 + m.rho3 / (1.0 + m.rho3);
            Ok([
                round(coupling / m.rho2.sqrt()),
                round(0.5 / (1.0 + m.rho3) + 0.3),
                0.0,
            ])
        };
        let limits = Limits {
            stroke: Some(0.01_f64.sqrt()),
            tyre_deflection: Some(1.0),
            control_force: None,
        };
        let start = Multipliers {
            rho2: 1.0,
            rho3: 1.0,
            rho_u: 0.0,
        };
        let (m, e) = solve(&limits, [1.0; 3], start, &mut oracle).unwrap();
        assert_eq!(m.rho3, 0.0, "{m:?}");
        assert!((m.rho2 / 1e4 - 1.0).abs() < 1e-9, "{m:?}");
        assert!((e[0] / 0.01 - 1.0).abs() < 1e-10);
        assert!(calls < 60, "{calls} designs");
    }

    /// Coordinate ascent from far off (both multipliers at 1e6) reaches the separable
    /// problem's maximizer: the inactive multiplier exactly zero (its limit holds there),
    /// the active one to the sweeps' tolerance.
    #[test]
    fn coordinate_ascent_finds_the_maximizer_from_far_off() {
        let c = [4e-6, 2e-6, 1.0];
        let mut oracle = |m: Multipliers| -> Result<[f64; 3], ModelError> {
            let l = m.as_array();
            Ok(std::array::from_fn(|i| c[i] / (1.0 + l[i])))
        };
        let mut search = Search {
            target: [1e-6, 4e-6, f64::INFINITY],
            scale: [1.0; 3],
            oracle: &mut oracle,
        };
        let mut l = [1e6, 1e6, 0.0];
        let mut e = search.eval(l).unwrap();
        assert_eq!(search.sweeps(&[0, 1], &mut l, &mut e).unwrap(), Line::Done);
        assert_eq!(l[1], 0.0, "{l:?}");
        assert!((e[0] / 1e-6).ln().abs() <= LINE_TOLERANCE, "{e:?}");
        assert!((l[0] / 3.0 - 1.0).abs() <= 2.0 * LINE_TOLERANCE, "{l:?}");
        assert!(search.kkt_residual(&[0, 1], &l, &e) <= LINE_TOLERANCE);
    }

    #[test]
    fn a_limit_no_weight_can_meet_is_infeasible() {
        // E never falls below 1e-6: a limit of 1e-6 (variance) cannot be met.
        let mut oracle = |m: Multipliers| -> Result<[f64; 3], ModelError> {
            Ok([1e-6 + 1e-6 / (1.0 + m.rho2), 1.0, 1.0])
        };
        let limits = Limits {
            stroke: Some(1e-3 * 0.9),
            ..Limits::default()
        };
        let res = solve(&limits, [1.0; 3], Multipliers::default(), &mut oracle);
        assert!(
            matches!(res, Err(DualFailure::Infeasible(ref v)) if v == &vec![0]),
            "{res:?}"
        );
    }
}
