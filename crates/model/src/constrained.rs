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
//! Jacobian and a backtracking step on the residual norm; a multiplier that falls below
//! [`INACTIVE_BELOW`] of its scale leaves the active set, and a violated limit joins it.
//!
//! The equivalent-linearization iteration ([`crate::evaluate_constrained`]) runs this once
//! per pass, warm-started from the previous pass's multipliers.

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
    /// multipliers are its dual variables.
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
    fn as_array(self) -> [f64; 3] {
        [self.rho2, self.rho3, self.rho_u]
    }

    fn from_array(l: [f64; 3]) -> Self {
        Self {
            rho2: l[0],
            rho3: l[1],
            rho_u: l[2],
        }
    }
}

/// A multiplier below this fraction of its scale is zero: its limit is not active.
pub const INACTIVE_BELOW: f64 = 1e-9;

/// A multiplier above this multiple of its scale means the limit cannot be met: the design
/// would need an unbounded weight on it.
const INFEASIBLE_ABOVE: f64 = 1e12;

/// The KKT residual (relative, `|E_i / limit_i^2 - 1|`) at which the multipliers are
/// accepted.
pub const TOLERANCE: f64 = 1e-11;

/// Newton iterations of one active set, and changes of the active set.
const NEWTON_LIMIT: usize = 60;
const ACTIVE_SET_CHANGES: usize = 8;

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

/// The multipliers of `limits` from `start` (the previous pass's, or zero), with `scale`
/// the natural size of each multiplier (the objective over the limit squared). The
/// variances at the result are returned with it.
pub(crate) fn solve(
    limits: &Limits,
    scale: [f64; 3],
    start: Multipliers,
    oracle: &mut Oracle<'_>,
) -> Result<(Multipliers, [f64; 3]), DualFailure> {
    let lim = limits.values();
    let target: [f64; 3] = std::array::from_fn(|i| lim[i].map_or(f64::INFINITY, |v| v * v));
    let mut l = start.as_array();
    for i in 0..3 {
        if lim[i].is_none() {
            l[i] = 0.0;
        }
    }
    let mut e = oracle(Multipliers::from_array(l))?;
    for _ in 0..ACTIVE_SET_CHANGES {
        // The active set: limits with a positive multiplier, and violated ones.
        let active: Vec<usize> = (0..3)
            .filter(|&i| lim[i].is_some() && (l[i] > 0.0 || e[i] > target[i]))
            .collect();
        if active.is_empty() {
            return Ok((Multipliers::from_array(l), e));
        }
        for &i in &active {
            if l[i] <= 0.0 {
                l[i] = scale[i];
            }
        }
        e = oracle(Multipliers::from_array(l))?;
        let residual = |e: &[f64; 3]| -> Vec<f64> {
            active.iter().map(|&i| (e[i] / target[i]).ln()).collect()
        };
        let norm = |r: &[f64]| r.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let mut r = residual(&e);
        let mut converged = norm(&r) <= TOLERANCE;
        let mut iterations = 0;
        let mut dropped = false;
        while !converged {
            iterations += 1;
            if iterations > NEWTON_LIMIT {
                if drop_over_satisfied(&active, &mut l, &e, &target) {
                    dropped = true;
                    break;
                }
                return Err(stalled(&active, l, e, &target, scale, norm(&r), oracle));
            }
            // Jacobian of ln E_active with respect to ln l_active, by forward differences.
            let k = active.len();
            let mut jac = vec![0.0; k * k];
            for (c, &j) in active.iter().enumerate() {
                let mut lp = l;
                lp[j] *= JACOBIAN_STEP.exp();
                // A design that fails a hair from one that solves: the search is at the
                // edge of what the solvers resolve (multipliers of 1e19 for a limit no
                // design meets), which is a stall, as in the line search below.
                let Ok(ep) = oracle(Multipliers::from_array(lp)) else {
                    return Err(stalled(&active, l, e, &target, scale, norm(&r), oracle));
                };
                let rp = residual(&ep);
                for row in 0..k {
                    jac[row * k + c] = (rp[row] - r[row]) / JACOBIAN_STEP;
                }
            }
            let Some(step) = solve_dense(&jac, &r, k) else {
                if drop_over_satisfied(&active, &mut l, &e, &target) {
                    dropped = true;
                    break;
                }
                return Err(stalled(&active, l, e, &target, scale, norm(&r), oracle));
            };
            // Backtracking on the residual norm, from the full Newton step (capped at a
            // factor of e^4 per iteration in each multiplier).
            let cap = step.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let mut t = if cap > 4.0 { 4.0 / cap } else { 1.0 };
            let mut accepted = false;
            for _ in 0..30 {
                let mut lt = l;
                for (c, &j) in active.iter().enumerate() {
                    lt[j] = l[j] * (-t * step[c]).exp();
                }
                // A design that fails at a trial point: a shorter step.
                if let Ok(et) = oracle(Multipliers::from_array(lt)) {
                    let rt = residual(&et);
                    if norm(&rt) < norm(&r) || norm(&rt) <= TOLERANCE {
                        l = lt;
                        e = et;
                        r = rt;
                        accepted = true;
                        break;
                    }
                }
                t *= 0.5;
            }
            if !accepted {
                if drop_over_satisfied(&active, &mut l, &e, &target) {
                    dropped = true;
                    break;
                }
                return Err(stalled(&active, l, e, &target, scale, norm(&r), oracle));
            }
            let unbounded: Vec<usize> = active
                .iter()
                .copied()
                .filter(|&i| l[i] > INFEASIBLE_ABOVE * scale[i] && e[i] > target[i])
                .collect();
            if !unbounded.is_empty() {
                return Err(DualFailure::Infeasible(unbounded));
            }
            if active.iter().any(|&i| l[i] < INACTIVE_BELOW * scale[i]) {
                break;
            }
            converged = norm(&r) <= TOLERANCE;
        }
        if dropped {
            e = oracle(Multipliers::from_array(l))?;
            continue;
        }
        // A multiplier driven to zero leaves the set: its limit holds without it.
        let mut changed = false;
        for &i in &active {
            if l[i] < INACTIVE_BELOW * scale[i] {
                l[i] = 0.0;
                changed = true;
            }
        }
        if changed {
            e = oracle(Multipliers::from_array(l))?;
            continue;
        }
        let violated = (0..3).any(|i| lim[i].is_some() && l[i] == 0.0 && e[i] > target[i]);
        if !violated {
            return Ok((Multipliers::from_array(l), e));
        }
    }
    Err(DualFailure::NotConverged {
        residual: f64::INFINITY,
    })
}

/// When Newton's method stalls on an active set that holds a limit met with room to spare
/// (its multiplier wants to be zero, which ln l cannot reach), those multipliers are set
/// to zero and the active set changes; `false` if there is none.
fn drop_over_satisfied(
    active: &[usize],
    l: &mut [f64; 3],
    e: &[f64; 3],
    target: &[f64; 3],
) -> bool {
    let over: Vec<usize> = active
        .iter()
        .copied()
        .filter(|&i| e[i] < target[i])
        .collect();
    if over.is_empty() || over.len() == active.len() && active.len() == 1 {
        return false;
    }
    for i in over {
        l[i] = 0.0;
    }
    true
}

/// Why Newton's method stalled at `l` (variances `e`): the limits still violated are
/// infeasible if even weights of [`INFEASIBLE_ABOVE`] times their scale (or a design that
/// fails there) do not meet them; otherwise the search did not converge.
fn stalled(
    active: &[usize],
    l: [f64; 3],
    e: [f64; 3],
    target: &[f64; 3],
    scale: [f64; 3],
    residual: f64,
    oracle: &mut Oracle<'_>,
) -> DualFailure {
    let violated: Vec<usize> = active
        .iter()
        .copied()
        .filter(|&i| e[i] > target[i])
        .collect();
    if violated.is_empty() {
        return DualFailure::NotConverged { residual };
    }
    let mut probe = l;
    for &i in &violated {
        probe[i] = probe[i].max(INFEASIBLE_ABOVE * scale[i]);
    }
    match oracle(Multipliers::from_array(probe)) {
        Ok(ep) if violated.iter().all(|&i| ep[i] <= target[i]) => {
            DualFailure::NotConverged { residual }
        }
        Ok(ep) => DualFailure::Infeasible(
            violated
                .into_iter()
                .filter(|&i| ep[i] > target[i])
                .collect(),
        ),
        Err(_) => DualFailure::Infeasible(violated),
    }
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
