//! The best passive suspension: the parameters, within bounds, that minimize the passive
//! performance index J (or the RMS sprung-mass acceleration) of the equivalent-linear model
//! (docs/model.md sections 6 and 9), optionally under limits on RMS stroke and tyre
//! deflection.
//!
//! Method. Each variable is searched in the logarithm of its value through MINUIT's sine
//! transform ([`crate::bounds`]), which makes the problem unconstrained, by argmin's
//! Nelder-Mead simplex on the objective divided by its value at the base point. Nelder-Mead
//! needs no derivatives, so a trial point whose evaluation fails or does not converge can
//! be given a large cost ([`Settings::failed_cost`]) without breaking the method: such a
//! point is never the optimum, which is always re-evaluated and must have converged.
//! Limits `g_i = value_i / limit_i - 1 <= 0` are met by the augmented Lagrangian of
//! Powell-Hestenes-Rockafellar for inequalities,
//!
//! ```text
//! L(x) = f(x) + sum_i (max(0, l_i + mu g_i)^2 - l_i^2) / (2 mu)
//! ```
//!
//! minimized for fixed multipliers `l_i` and penalty `mu`, after which
//! `l_i <- max(0, l_i + mu g_i)`, and `mu` grows tenfold when the largest violation did not
//! shrink to a quarter. It stops when `max_i |max(g_i, -l_i / mu)|` (feasibility and
//! complementarity together) is below [`Settings::limit_tolerance`].
//!
//! ## Reference
//!
//! Nelder & Mead (1965), "A simplex method for function minimization", *The Computer
//! Journal* 7. Nocedal & Wright (2006), *Numerical Optimization*, 2nd ed., section 17.4
//! (the augmented Lagrangian for inequality constraints). Birgin & Martinez (2014),
//! *Practical Augmented Lagrangian Methods for Constrained Optimization*, SIAM (the
//! penalty update and the stopping measure).

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Error as ArgminError, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use ridelab_model::{evaluate, parameter, Control, Evaluation, ModelKind, Params, ValidRange};

use crate::bounds::LogBounds;
use crate::{OptimizeError, Report, Status};

/// One parameter to vary, within `[lower, upper]` (both > 0, searched in log space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    pub key: &'static str,
    pub lower: f64,
    pub upper: f64,
}

impl Variable {
    /// A variable of the parameter `key`.
    ///
    /// # Errors
    ///
    /// `UnknownKey` (as a model error) for a key that is not a parameter; `InvalidBounds`
    /// unless `0 < lower < upper`, both finite and in the key's valid range.
    pub fn new(key: &str, lower: f64, upper: f64) -> Result<Self, OptimizeError> {
        let p = parameter(key).ok_or_else(|| ridelab_model::ModelError::UnknownKey {
            key: key.to_string(),
        })?;
        let bad = |expected| OptimizeError::InvalidBounds {
            key: key.to_string(),
            lower,
            upper,
            expected,
        };
        if !(lower.is_finite() && upper.is_finite() && 0.0 < lower && lower < upper) {
            return Err(bad(
                "finite bounds with 0 < LO < HI (the search is in log space)",
            ));
        }
        if !(p.range.contains(lower) && p.range.contains(upper)) {
            return Err(bad(p.expected()));
        }
        Ok(Self {
            key: p.key,
            lower,
            upper,
        })
    }

    /// The default variable of a key: within a decade of its value in `base`.
    ///
    /// # Errors
    ///
    /// As [`Variable::new`] (a base value of 0, or a decade that leaves the key's range).
    pub fn decade(key: &str, base: &Params) -> Result<Self, OptimizeError> {
        let v = base.get(key)?;
        let (mut lower, mut upper) = (v / 10.0, v * 10.0);
        // A decade may cross a closed end of the range (alpha <= 1): stop at the end.
        if let Some(p) = parameter(key) {
            if let ValidRange::Between(lo, hi) = p.range {
                lower = lower.max(lo);
                upper = upper.min(hi);
            }
        }
        Self::new(key, lower, upper)
    }
}

/// What is minimized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The passive J = rho1 J1 + rho2 J2 + rho3 J3 (J4 = 0 without control).
    J,
    /// The RMS sprung-mass acceleration, sqrt(J1).
    RmsAcceleration,
    /// The ISO 2631-1 Wk-weighted RMS acceleration.
    RmsWeightedAcceleration,
    /// The RMS dynamic tyre load over the static wheel load.
    DynamicLoadRatio,
}

impl Objective {
    /// The output name of `ridelab eval --json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::J => "J",
            Self::RmsAcceleration => "rms_acceleration",
            Self::RmsWeightedAcceleration => "rms_weighted_acceleration",
            Self::DynamicLoadRatio => "dynamic_load_ratio",
        }
    }

    fn of(self, e: &Evaluation) -> f64 {
        match self {
            Self::J => e.metrics.j,
            Self::RmsAcceleration => e.metrics.rms_acceleration(),
            Self::RmsWeightedAcceleration => e.iso.rms_weighted_acceleration(),
            Self::DynamicLoadRatio => e.iso.dynamic_load_ratio,
        }
    }
}

/// An RMS response a passive design can be limited in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    RmsStroke,
    RmsTyreDeflection,
    RmsWeightedAcceleration,
    DynamicLoadRatio,
}

impl Metric {
    /// Every metric that can be limited.
    pub const ALL: [Metric; 4] = [
        Metric::RmsStroke,
        Metric::RmsTyreDeflection,
        Metric::RmsWeightedAcceleration,
        Metric::DynamicLoadRatio,
    ];

    /// The output name of `ridelab eval --json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::RmsStroke => "rms_stroke",
            Self::RmsTyreDeflection => "rms_tyre_deflection",
            Self::RmsWeightedAcceleration => "rms_weighted_acceleration",
            Self::DynamicLoadRatio => "dynamic_load_ratio",
        }
    }

    /// The metric of an output name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    fn of(self, e: &Evaluation) -> f64 {
        match self {
            Self::RmsStroke => e.metrics.rms_stroke(),
            Self::RmsTyreDeflection => e.metrics.rms_tyre_deflection(),
            Self::RmsWeightedAcceleration => e.iso.rms_weighted_acceleration(),
            Self::DynamicLoadRatio => e.iso.dynamic_load_ratio,
        }
    }
}

/// `metric <= value` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub metric: Metric,
    pub value: f64,
}

/// What to optimize: the base point, the variables and their bounds, the objective and the
/// limits.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveProblem {
    pub base: Params,
    pub model: ModelKind,
    pub variables: Vec<Variable>,
    pub objective: Objective,
    pub limits: Vec<Limit>,
}

impl PassiveProblem {
    /// The issue's default: J of the non-linear model over `vehicle.damping` and
    /// `vehicle.stiffness`, each within a decade of its base value, with no limit.
    ///
    /// # Errors
    ///
    /// As [`Variable::decade`].
    pub fn new(base: Params) -> Result<Self, OptimizeError> {
        Ok(Self {
            base,
            model: ModelKind::Nonlinear,
            variables: vec![
                Variable::decade("vehicle.damping", &base)?,
                Variable::decade("vehicle.stiffness", &base)?,
            ],
            objective: Objective::J,
            limits: Vec::new(),
        })
    }
}

/// Tolerances and limits of the search.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The equivalent-linearization settings of every evaluation.
    pub evaluation: ridelab_model::Settings,
    /// Nelder-Mead stops when the standard deviation of the simplex's costs (the objective
    /// relative to the base point's) falls below this (default 1e-10).
    pub tolerance: f64,
    /// Nelder-Mead iterations per (inner) minimization (default 500).
    pub max_iterations: u64,
    /// The initial simplex: each vertex moves one internal variable by this much (radians
    /// of the sine transform; default 0.4, about a factor 2.5 in the parameter from the
    /// centre of a two-decade range).
    pub initial_step: f64,
    /// The cost of a trial point whose evaluation failed or did not converge, relative to
    /// the base point's (default 1e6).
    pub failed_cost: f64,
    /// Largest relative violation of a limit (and complementarity) at which the augmented
    /// Lagrangian has converged (default 1e-6).
    pub limit_tolerance: f64,
    /// Outer (multiplier) iterations of the augmented Lagrangian (default 30).
    pub max_outer_iterations: usize,
    /// The initial penalty mu (default 10).
    pub initial_penalty: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            evaluation: ridelab_model::Settings::default(),
            tolerance: 1e-10,
            max_iterations: 500,
            initial_step: 0.4,
            failed_cost: 1e6,
            limit_tolerance: 1e-6,
            max_outer_iterations: 30,
            initial_penalty: 10.0,
        }
    }
}

impl Settings {
    fn validate(&self) -> Result<(), OptimizeError> {
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "tolerance",
                self.tolerance,
                self.tolerance > 0.0,
                "a finite tolerance > 0",
            ),
            (
                "max_iterations",
                self.max_iterations as f64,
                self.max_iterations > 0,
                "at least one iteration",
            ),
            (
                "initial_step",
                self.initial_step,
                self.initial_step > 0.0,
                "a step > 0",
            ),
            (
                "failed_cost",
                self.failed_cost,
                self.failed_cost > 1.0,
                "a cost > 1",
            ),
            (
                "limit_tolerance",
                self.limit_tolerance,
                self.limit_tolerance > 0.0,
                "a finite tolerance > 0",
            ),
            (
                "initial_penalty",
                self.initial_penalty,
                self.initial_penalty > 0.0,
                "a penalty > 0",
            ),
        ];
        for (name, value, ok, expected) in checks {
            if !(ok && value.is_finite()) {
                return Err(OptimizeError::InvalidSetting {
                    name,
                    value,
                    expected,
                });
            }
        }
        if self.max_outer_iterations == 0 {
            return Err(OptimizeError::InvalidSetting {
                name: "max_outer_iterations",
                value: 0.0,
                expected: "at least one outer iteration",
            });
        }
        Ok(())
    }
}

/// The relative distance to a bound within which a variable's optimum is on the bound.
pub const AT_BOUND: f64 = 1e-6;

/// A limit at the optimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitReport {
    pub limit: Limit,
    /// The metric's value at the optimum, m.
    pub value: f64,
    /// The multiplier of `value / limit - 1 <= 0` (relative to the base objective).
    pub multiplier: f64,
    /// Whether the limit binds: a positive multiplier.
    pub active: bool,
}

/// The best passive design found.
#[derive(Debug, Clone)]
pub struct PassiveOptimum {
    /// The variables' values at the optimum, in the problem's order.
    pub optimum: Vec<(&'static str, f64)>,
    /// The passive evaluation at the optimum (converged).
    pub evaluation: Evaluation,
    /// The objective at the optimum.
    pub objective: f64,
    /// The objective at the base point.
    pub base_objective: f64,
    /// The variables whose optimum is on a bound (within [`AT_BOUND`]): the bounds, not
    /// the physics, stopped the search there.
    pub at_bounds: Vec<&'static str>,
    pub limits: Vec<LimitReport>,
    pub report: Report,
}

/// The objective (and limits) of one trial point, for argmin.
struct Trial<'a> {
    problem: &'a PassiveProblem,
    settings: &'a Settings,
    bounds: Vec<LogBounds>,
    /// The base objective, which scales the cost to about 1.
    scale: f64,
    multipliers: Vec<f64>,
    penalty: f64,
    evaluations: Cell<usize>,
    last_error: RefCell<Option<String>>,
}

impl Trial<'_> {
    fn params(&self, x: &[f64]) -> Params {
        let mut p = self.problem.base;
        for ((v, b), &xi) in self.problem.variables.iter().zip(&self.bounds).zip(x) {
            // In range by construction: the bounds were checked against the key's range.
            let _ = p.set(v.key, b.external(xi));
        }
        p
    }

    /// A converged evaluation of the internal point `x`, or why not.
    fn evaluate(&self, x: &[f64]) -> Result<Evaluation, String> {
        self.evaluations.set(self.evaluations.get() + 1);
        let p = self.params(x);
        match evaluate(
            &p,
            Control::Passive,
            self.problem.model,
            &self.settings.evaluation,
        ) {
            Ok(e) if e.report.converged() => Ok(e),
            Ok(e) => Err(e
                .report
                .reason()
                .unwrap_or_else(|| "not converged".to_string())),
            Err(e) => Err(e.to_string()),
        }
    }

    /// `g_i = value_i / limit_i - 1`.
    fn constraints(&self, e: &Evaluation) -> Vec<f64> {
        self.problem
            .limits
            .iter()
            .map(|l| l.metric.of(e) / l.value - 1.0)
            .collect()
    }

    fn lagrangian(&self, e: &Evaluation) -> f64 {
        let f = self.problem.objective.of(e) / self.scale;
        let mu = self.penalty;
        f + self
            .constraints(e)
            .iter()
            .zip(&self.multipliers)
            .map(|(&g, &l)| ((l + mu * g).max(0.0).powi(2) - l * l) / (2.0 * mu))
            .sum::<f64>()
    }
}

impl CostFunction for &Trial<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        Ok(match self.evaluate(x) {
            Ok(e) => {
                let c = self.lagrangian(&e);
                if c.is_finite() {
                    c
                } else {
                    self.settings.failed_cost
                }
            }
            Err(why) => {
                *self.last_error.borrow_mut() = Some(why);
                self.settings.failed_cost
            }
        })
    }
}

/// One Nelder-Mead minimization from `x0`: the best point, its cost, the iterations and
/// how it ended.
fn minimize(
    trial: &Trial,
    x0: &[f64],
    settings: &Settings,
) -> Result<(Vec<f64>, f64, u64, TerminationReason), OptimizeError> {
    let mut simplex = vec![x0.to_vec()];
    for i in 0..x0.len() {
        let mut v = x0.to_vec();
        // Step towards the middle of the range, so that a start on a bound (x = +-pi/2,
        // where the transform is flat) still spans a simplex.
        v[i] += if v[i] > 0.0 {
            -settings.initial_step
        } else {
            settings.initial_step
        };
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(settings.tolerance)
        .map_err(solver_error)?;
    let result = Executor::new(trial, solver)
        .configure(|s| s.max_iters(settings.max_iterations))
        .run()
        .map_err(solver_error)?;
    let state = result.state();
    let best = state
        .get_best_param()
        .cloned()
        .unwrap_or_else(|| x0.to_vec());
    let reason = state
        .get_termination_reason()
        .cloned()
        .unwrap_or(TerminationReason::SolverExit("unknown".into()));
    Ok((best, state.get_best_cost(), state.get_iter(), reason))
}

fn solver_error(e: ArgminError) -> OptimizeError {
    OptimizeError::Solver {
        message: e.to_string(),
    }
}

/// Minimizes the problem's objective over its variables, within their bounds and under its
/// limits.
///
/// # Errors
///
/// No variable, a key given twice, a limit that is not positive and finite, invalid
/// settings; a base point that cannot be evaluated (the model's error) or does not
/// converge; no converged trial point; argmin's own errors.
pub fn optimize_passive(
    problem: &PassiveProblem,
    settings: &Settings,
) -> Result<PassiveOptimum, OptimizeError> {
    settings.validate()?;
    if problem.variables.is_empty() {
        return Err(OptimizeError::InvalidKey {
            key: String::new(),
            why: "no parameter to vary",
        });
    }
    for (i, v) in problem.variables.iter().enumerate() {
        if problem.variables[..i].iter().any(|w| w.key == v.key) {
            return Err(OptimizeError::InvalidKey {
                key: v.key.to_string(),
                why: "varied twice",
            });
        }
    }
    for (i, l) in problem.limits.iter().enumerate() {
        if !(l.value > 0.0 && l.value.is_finite()) {
            return Err(OptimizeError::InvalidLimit {
                name: l.metric.name().to_string(),
                value: l.value,
                expected: "a finite RMS value > 0 m",
            });
        }
        if problem.limits[..i].iter().any(|m| m.metric == l.metric) {
            return Err(OptimizeError::InvalidLimit {
                name: l.metric.name().to_string(),
                value: l.value,
                expected: "one limit per metric",
            });
        }
    }
    let base = evaluate(
        &problem.base,
        Control::Passive,
        problem.model,
        &settings.evaluation,
    )?;
    let base_objective = problem.objective.of(&base);
    if !base.report.converged()
        || base_objective.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return Err(OptimizeError::NoConvergedPoint {
            evaluations: 1,
            last: format!(
                "the base point: {}",
                base.report
                    .reason()
                    .unwrap_or_else(|| format!("objective {base_objective}"))
            ),
        });
    }
    let bounds: Vec<LogBounds> = problem
        .variables
        .iter()
        .map(|v| LogBounds::new(v.lower, v.upper))
        .collect();
    let mut x: Vec<f64> = problem
        .variables
        .iter()
        .zip(&bounds)
        .map(|(v, b)| b.internal(v.key_value(&problem.base)))
        .collect();
    let mut trial = Trial {
        problem,
        settings,
        bounds,
        scale: base_objective,
        multipliers: vec![0.0; problem.limits.len()],
        penalty: settings.initial_penalty,
        evaluations: Cell::new(1),
        last_error: RefCell::new(None),
    };

    let mut iterations = 0;
    let mut outer = 0;
    let mut status = Status::Converged;
    let mut termination;
    let mut previous_violation = f64::INFINITY;
    loop {
        outer += 1;
        let (best, cost, iters, reason) = minimize(&trial, &x, settings)?;
        iterations += iters;
        x = best;
        if cost >= settings.failed_cost {
            return Err(OptimizeError::NoConvergedPoint {
                evaluations: trial.evaluations.get(),
                last: trial.last_error.borrow().clone().unwrap_or_default(),
            });
        }
        let inner_converged = reason == TerminationReason::SolverConverged;
        termination = reason.text().to_string();
        if problem.limits.is_empty() {
            if !inner_converged {
                status = Status::MaxIterations;
            }
            break;
        }
        let e = trial
            .evaluate(&x)
            .map_err(|last| OptimizeError::NoConvergedPoint {
                evaluations: trial.evaluations.get(),
                last,
            })?;
        let g = trial.constraints(&e);
        let mu = trial.penalty;
        let measure = g
            .iter()
            .zip(&trial.multipliers)
            .map(|(&g, &l)| g.max(-l / mu).abs())
            .fold(0.0, f64::max);
        for (l, &g) in trial.multipliers.iter_mut().zip(&g) {
            *l = (*l + mu * g).max(0.0);
        }
        let violation = g.iter().fold(0.0_f64, |a, &g| a.max(g));
        if measure <= settings.limit_tolerance && inner_converged {
            termination = format!(
                "augmented Lagrangian converged in {outer} outer iterations (last inner \
                 solve: {termination})"
            );
            break;
        }
        if outer >= settings.max_outer_iterations {
            status = if violation > settings.limit_tolerance {
                Status::LimitsViolated
            } else {
                Status::MaxIterations
            };
            termination = format!(
                "augmented Lagrangian stopped after {outer} outer iterations, largest \
                 relative violation {violation:e} (last inner solve: {termination})"
            );
            break;
        }
        if violation > 0.25 * previous_violation {
            trial.penalty *= 10.0;
        }
        previous_violation = violation;
    }

    let evaluation = trial
        .evaluate(&x)
        .map_err(|last| OptimizeError::NoConvergedPoint {
            evaluations: trial.evaluations.get(),
            last,
        })?;
    let optimum: Vec<(&'static str, f64)> = problem
        .variables
        .iter()
        .zip(&trial.bounds)
        .zip(&x)
        .map(|((v, b), &xi)| (v.key, b.external(xi)))
        .collect();
    let limits = problem
        .limits
        .iter()
        .zip(&trial.multipliers)
        .map(|(&limit, &multiplier)| LimitReport {
            limit,
            value: limit.metric.of(&evaluation),
            multiplier,
            active: multiplier > 0.0,
        })
        .collect();
    let at_bounds = problem
        .variables
        .iter()
        .zip(&optimum)
        .filter(|(v, (_, x))| {
            (x / v.lower - 1.0).abs() <= AT_BOUND || (x / v.upper - 1.0).abs() <= AT_BOUND
        })
        .map(|(v, _)| v.key)
        .collect();
    Ok(PassiveOptimum {
        optimum,
        at_bounds,
        objective: problem.objective.of(&evaluation),
        base_objective,
        evaluation,
        limits,
        report: Report {
            status,
            iterations,
            evaluations: trial.evaluations.get(),
            termination,
        },
    })
}

impl Variable {
    fn key_value(&self, p: &Params) -> f64 {
        // The key was checked when the variable was made.
        p.get(self.key).unwrap_or(self.lower)
    }
}
