//! Identification of the Bouc-Wen spring (docs/model.md section 2) from a measured
//! force-deflection record: the spring force
//!
//! ```text
//! F = alpha k q + (1 - alpha) k z,   z' = A q' - gamma |q'| z |z|^(n-1) - eta q' |z|^n
//! ```
//!
//! fitted by least squares to the measured force along the measured deflection.
//!
//! **What the force determines.** Scaling z by any c > 0 maps (A, (1 - alpha) k, gamma,
//! eta) to (c A, (1 - alpha) k / c, gamma c^(1-n), eta c^(1-n)) and leaves F unchanged (for
//! n = 1, A and (1 - alpha) k trade off exactly and gamma, eta do not move). So A is never
//! fitted: it is fixed (by default at the base parameters' value), and the record
//! determines alpha k, (1 - alpha) k A, gamma A^(n-1), eta A^(n-1) and n; with A fixed,
//! these give k, alpha, gamma, eta and n one to one. Any of them can be fixed as well.
//!
//! Method. Bouc-Wen is rate-independent: z is a function of the deflection path alone, so
//! the record's time only orders the samples. Between samples the deflection is taken as
//! linear, and z follows it by RK4 in q ([`ridelab_model::hysteresis::advance`]) from
//! z = 0 at the first sample (the record starts from a relaxed spring). The force is linear
//! in alpha k and (1 - alpha) k given z, so these are solved in closed form for every
//! trial of (gamma, eta, n) (variable projection, Golub & Pereyra 1973; with bounds
//! alpha in [0, 1] by the best feasible face), and argmin's Nelder-Mead searches only
//! ln gamma, ln eta and sqrt(n - 1) (n = 1 + v^2), started from the best of a coarse grid in
//! (gamma, eta) and restarted once from its own result.
//!
//! ## Reference
//!
//! Wen (1976), "Method for random vibration of hysteretic systems", *J. Engineering
//! Mechanics Division (ASCE)* 102. Golub & Pereyra (1973), "The differentiation of
//! pseudo-inverses and nonlinear least squares problems whose variables separate", *SIAM J.
//! Numerical Analysis* 10. Nelder & Mead (1965), *The Computer Journal* 7.

use std::cell::Cell;
use std::io::BufRead;

use argmin::core::{CostFunction, Error as ArgminError, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use ridelab_model::hysteresis::advance;
use ridelab_model::{Hysteresis, Params};

use crate::{OptimizeError, Report, Status};

/// The keys of the spring, in the order of the output.
pub const SPRING_KEYS: [&str; 6] = [
    "vehicle.stiffness",
    "hysteresis.alpha",
    "hysteresis.A",
    "hysteresis.gamma",
    "hysteresis.eta",
    "hysteresis.n",
];

/// The header a record's first line must have.
pub const RECORD_HEADER: &str = "time,deflection,force";

/// The fewest samples a record may have.
pub const MIN_SAMPLES: usize = 8;

/// A measured force-deflection record, SI units: time (s, strictly increasing), deflection
/// q (m) and spring force (N).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Record {
    pub time: Vec<f64>,
    pub deflection: Vec<f64>,
    pub force: Vec<f64>,
}

/// Reads a record: the header `time,deflection,force`, then one sample per line. Blank
/// lines are skipped.
///
/// # Errors
///
/// `Record` naming the 1-based line of a wrong header, a row without exactly three finite
/// numbers, a time that does not increase, or (line 0) a read failure or fewer than
/// [`MIN_SAMPLES`] samples.
pub fn read_record<R: BufRead>(reader: R) -> Result<Record, OptimizeError> {
    let mut record = Record::default();
    let bad = |line: usize, message: String| OptimizeError::Record { line, message };
    let mut header = false;
    for (i, text) in reader.lines().enumerate() {
        let line = i + 1;
        let text = text.map_err(|e| bad(line, format!("cannot read: {e}")))?;
        let text = text.trim_start_matches('\u{feff}').trim();
        if !header {
            let fields: Vec<&str> = text.split(',').map(str::trim).collect();
            if fields.join(",") != RECORD_HEADER {
                return Err(bad(
                    line,
                    format!("expected the header `{RECORD_HEADER}`, found `{text}`"),
                ));
            }
            header = true;
            continue;
        }
        if text.is_empty() {
            continue;
        }
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        if fields.len() != 3 {
            return Err(bad(
                line,
                format!(
                    "expected 3 fields (time,deflection,force), found {}: `{text}`",
                    fields.len()
                ),
            ));
        }
        let mut values = [0.0; 3];
        for (j, (f, name)) in fields
            .iter()
            .zip(["time", "deflection", "force"])
            .enumerate()
        {
            values[j] = f
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(line, format!("{name} `{f}` is not a finite number")))?;
        }
        if let Some(&last) = record.time.last() {
            if values[0] <= last {
                return Err(bad(
                    line,
                    format!("time {} does not increase (previous {last})", values[0]),
                ));
            }
        }
        record.time.push(values[0]);
        record.deflection.push(values[1]);
        record.force.push(values[2]);
    }
    if !header {
        return Err(bad(
            1,
            format!("empty record: expected the header `{RECORD_HEADER}`"),
        ));
    }
    if record.time.len() < MIN_SAMPLES {
        return Err(bad(
            0,
            format!(
                "{} samples: a record needs at least {MIN_SAMPLES}",
                record.time.len()
            ),
        ));
    }
    Ok(record)
}

/// What to fit: the record, the base parameters (which give the value of A unless it is
/// fixed, and every parameter the spring does not use) and the keys of [`SPRING_KEYS`]
/// pinned to a value.
#[derive(Debug, Clone, PartialEq)]
pub struct FitProblem {
    pub record: Record,
    pub base: Params,
    pub fixed: Vec<(&'static str, f64)>,
}

/// Tolerances and limits of the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    /// Nelder-Mead stops when the standard deviation of the simplex's costs (the sum of
    /// squared residuals relative to the sum of squared forces) is below this (default
    /// 1e-16: well below a change of the parameters by their noise-limited standard error).
    pub tolerance: f64,
    /// Nelder-Mead iterations per run (default 2000; there are two runs).
    pub max_iterations: u64,
    /// Largest product of the Bouc-Wen rate `n (gamma + eta) |z|^(n-1)` and the deflection
    /// of one RK4 step (default 0.02), which sets the steps between two samples.
    pub max_step: f64,
    /// Most RK4 steps between two samples (default 256).
    pub max_substeps: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-16,
            max_iterations: 2000,
            max_step: 0.02,
            max_substeps: 256,
        }
    }
}

/// The fitted spring.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// The base parameters with the spring's keys fitted or fixed.
    pub params: Params,
    /// The six keys of [`SPRING_KEYS`] with their values.
    pub parameters: Vec<(&'static str, f64)>,
    /// The keys that were fixed (A always), with their values.
    pub fixed: Vec<(&'static str, f64)>,
    /// What the record determines whatever A is: `alpha k`, `(1 - alpha) k A`,
    /// `gamma A^(n-1)`, `eta A^(n-1)` (and n, among the parameters).
    pub combinations: Vec<(&'static str, f64)>,
    /// RMS of measured minus fitted force, N.
    pub rms_residual: f64,
    /// The fitted force at each sample, N.
    pub fitted_force: Vec<f64>,
    /// Why A is fixed, in words.
    pub note: String,
    pub report: Report,
}

/// The hysteretic displacement along the record's deflection, from z = 0; `None` if it
/// leaves the finite numbers.
fn hysteretic(h: &Hysteresis, q: &[f64], settings: &FitSettings) -> Option<Vec<f64>> {
    let mut z = Vec::with_capacity(q.len());
    let mut zi = 0.0_f64;
    z.push(zi);
    let gh = h.gamma + h.eta;
    let ultimate = if gh > 0.0 {
        (h.amplitude / gh).powf(1.0 / h.exponent)
    } else {
        0.0
    };
    for w in q.windows(2) {
        let dq = w[1] - w[0];
        let rate = h.exponent * gh * zi.abs().max(ultimate).powf(h.exponent - 1.0);
        let steps = (rate * dq.abs() / settings.max_step).ceil();
        let steps = if steps.is_finite() {
            (steps as usize).clamp(1, settings.max_substeps)
        } else {
            settings.max_substeps
        };
        zi = advance(h, zi, dq, steps);
        if !zi.is_finite() {
            return None;
        }
        z.push(zi);
    }
    Some(z)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `(k, alpha)` minimizing `|F - alpha k q - (1 - alpha) k z|` with k > 0, alpha in
/// [0, 1], either of them possibly fixed; `None` when no k > 0 fits.
fn linear_part(
    q: &[f64],
    z: &[f64],
    force: &[f64],
    k: Option<f64>,
    alpha: Option<f64>,
) -> Option<(f64, f64)> {
    let sse = |k: f64, a: f64| -> f64 {
        q.iter()
            .zip(z)
            .zip(force)
            .map(|((q, z), f)| (f - a * k * q - (1.0 - a) * k * z).powi(2))
            .sum()
    };
    match (k, alpha) {
        (Some(k), Some(a)) => Some((k, a)),
        (None, Some(a)) => {
            let w: Vec<f64> = q
                .iter()
                .zip(z)
                .map(|(q, z)| a * q + (1.0 - a) * z)
                .collect();
            let k = dot(force, &w) / dot(&w, &w);
            (k > 0.0 && k.is_finite()).then_some((k, a))
        }
        (Some(k), None) => {
            // F - k z = alpha k (q - z): one unknown, the clamp is the bounded optimum.
            let d: Vec<f64> = q.iter().zip(z).map(|(q, z)| k * (q - z)).collect();
            let r: Vec<f64> = force.iter().zip(z).map(|(f, z)| f - k * z).collect();
            let a = (dot(&r, &d) / dot(&d, &d)).clamp(0.0, 1.0);
            a.is_finite().then_some((k, a))
        }
        (None, None) => {
            // F = ke q + kz z with ke = alpha k >= 0, kz = (1 - alpha) k >= 0.
            let (qq, qz, zz) = (dot(q, q), dot(q, z), dot(z, z));
            let (fq, fz) = (dot(force, q), dot(force, z));
            let det = qq * zz - qz * qz;
            let mut candidates = Vec::with_capacity(3);
            if det > 1e-12 * qq * zz {
                let ke = (fq * zz - fz * qz) / det;
                let kz = (fz * qq - fq * qz) / det;
                if ke >= 0.0 && kz >= 0.0 && ke + kz > 0.0 {
                    candidates.push((ke + kz, ke / (ke + kz)));
                }
            }
            // The faces alpha = 1 (no hysteresis) and alpha = 0 (no elastic part).
            if fq > 0.0 && qq > 0.0 {
                candidates.push((fq / qq, 1.0));
            }
            if fz > 0.0 && zz > 0.0 {
                candidates.push((fz / zz, 0.0));
            }
            candidates
                .into_iter()
                .filter(|(k, a)| k.is_finite() && a.is_finite())
                .min_by(|x, y| sse(x.0, x.1).total_cmp(&sse(y.0, y.1)))
        }
    }
}

/// The non-linear unknowns of a fit and the projected least-squares cost, for argmin.
struct Spring<'a> {
    record: &'a Record,
    settings: &'a FitSettings,
    amplitude: f64,
    stiffness: Option<f64>,
    alpha: Option<f64>,
    gamma: Option<f64>,
    eta: Option<f64>,
    exponent: Option<f64>,
    /// The sum of squared forces, which scales the cost.
    scale: f64,
    evaluations: Cell<usize>,
}

/// The full spring of one trial.
#[derive(Debug, Clone, Copy)]
struct Trial {
    k: f64,
    alpha: f64,
    h: Hysteresis,
    sse: f64,
}

impl Spring<'_> {
    /// gamma, eta, n of the internal variables (the free ones, in that order).
    fn shape(&self, x: &[f64]) -> (f64, f64, f64) {
        let mut it = x.iter();
        let gamma = self
            .gamma
            .unwrap_or_else(|| it.next().map_or(0.0, |v| v.exp()));
        let eta = self
            .eta
            .unwrap_or_else(|| it.next().map_or(0.0, |v| v.exp()));
        let n = self
            .exponent
            .unwrap_or_else(|| it.next().map_or(1.0, |v| 1.0 + v * v));
        (gamma, eta, n)
    }

    fn trial(&self, x: &[f64]) -> Option<Trial> {
        self.evaluations.set(self.evaluations.get() + 1);
        let (gamma, eta, exponent) = self.shape(x);
        let h = Hysteresis {
            alpha: 0.0,
            gamma,
            eta,
            amplitude: self.amplitude,
            exponent,
        };
        let q = &self.record.deflection;
        let z = hysteretic(&h, q, self.settings)?;
        let (k, alpha) = linear_part(q, &z, &self.record.force, self.stiffness, self.alpha)?;
        let sse: f64 = q
            .iter()
            .zip(&z)
            .zip(&self.record.force)
            .map(|((q, z), f)| (f - alpha * k * q - (1.0 - alpha) * k * z).powi(2))
            .sum();
        sse.is_finite().then_some(Trial {
            k,
            alpha,
            h: Hysteresis { alpha, ..h },
            sse,
        })
    }
}

impl CostFunction for &Spring<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        // A trial whose z leaves the numbers or that no k > 0 fits costs more than any
        // fit (the relative residual of the zero force is 1).
        Ok(self.trial(x).map_or(10.0, |t| t.sse / self.scale))
    }
}

fn nelder_mead(
    spring: &Spring,
    x0: &[f64],
    settings: &FitSettings,
) -> Result<(Vec<f64>, f64, u64, TerminationReason), OptimizeError> {
    let solver_error = |e: ArgminError| OptimizeError::Solver {
        message: e.to_string(),
    };
    let mut simplex = vec![x0.to_vec()];
    for i in 0..x0.len() {
        let mut v = x0.to_vec();
        v[i] += 0.5;
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(settings.tolerance)
        .map_err(solver_error)?;
    let result = Executor::new(spring, solver)
        .configure(|s| s.max_iters(settings.max_iterations))
        .run()
        .map_err(solver_error)?;
    let s = result.state();
    Ok((
        s.get_best_param().cloned().unwrap_or_else(|| x0.to_vec()),
        s.get_best_cost(),
        s.get_iter(),
        s.get_termination_reason()
            .cloned()
            .unwrap_or(TerminationReason::SolverExit("unknown".into())),
    ))
}

/// Fits the spring to the record.
///
/// # Errors
///
/// A fixed key that is not one of [`SPRING_KEYS`], given twice, or out of its range; a
/// record of fewer than [`MIN_SAMPLES`] samples, of mismatched columns, or whose force
/// is zero; no spring with k > 0 that fits (`NoConvergedPoint`); argmin's own errors.
pub fn fit_hysteresis(
    problem: &FitProblem,
    settings: &FitSettings,
) -> Result<FitResult, OptimizeError> {
    let record = &problem.record;
    let n = record.time.len();
    if n < MIN_SAMPLES || record.deflection.len() != n || record.force.len() != n {
        return Err(OptimizeError::Record {
            line: 0,
            message: format!("a record needs at least {MIN_SAMPLES} samples in three columns"),
        });
    }
    let mut params = problem.base;
    let mut fixed: Vec<(&'static str, f64)> = Vec::new();
    for &(key, value) in &problem.fixed {
        let Some(&key) = SPRING_KEYS.iter().find(|k| **k == key) else {
            return Err(OptimizeError::InvalidKey {
                key: key.to_string(),
                why: "not a key of the spring (vehicle.stiffness, hysteresis.alpha, A, gamma, \
                      eta, n)",
            });
        };
        if fixed.iter().any(|(k, _)| *k == key) {
            return Err(OptimizeError::InvalidKey {
                key: key.to_string(),
                why: "fixed twice",
            });
        }
        params.set(key, value)?;
        fixed.push((key, value));
    }
    if !fixed.iter().any(|(k, _)| *k == "hysteresis.A") {
        fixed.push(("hysteresis.A", params.hysteresis.amplitude));
    }
    let pinned = |key: &str| fixed.iter().find(|(k, _)| *k == key).map(|&(_, v)| v);
    let scale = dot(&record.force, &record.force);
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(OptimizeError::Record {
            line: 0,
            message: "the force is zero throughout: nothing to fit".into(),
        });
    }
    let spring = Spring {
        record,
        settings,
        amplitude: params.hysteresis.amplitude,
        stiffness: pinned("vehicle.stiffness"),
        alpha: pinned("hysteresis.alpha"),
        gamma: pinned("hysteresis.gamma"),
        eta: pinned("hysteresis.eta"),
        exponent: pinned("hysteresis.n"),
        scale,
        evaluations: Cell::new(0),
    };

    // Start: n as fixed, else 1; gamma and eta from a grid of decades around the value
    // A / q_max^n, at which z saturates within the record's amplitude.
    let q_max = record
        .deflection
        .iter()
        .fold(0.0_f64, |m, q| m.max(q.abs()));
    let n0 = spring.exponent.unwrap_or(1.0);
    let centre = (spring.amplitude / q_max.max(f64::MIN_POSITIVE).powf(n0)).ln();
    let grid: Vec<f64> = (-6..=6)
        .map(|i| centre + f64::from(i) * 0.5 * 10f64.ln())
        .collect();
    let free_shape = [spring.gamma.is_none(), spring.eta.is_none()];
    let mut x0 = Vec::new();
    let mut best = f64::INFINITY;
    let gammas: &[f64] = if free_shape[0] { &grid } else { &[0.0] };
    let etas: &[f64] = if free_shape[1] { &grid } else { &[0.0] };
    for &g in gammas {
        for &e in etas {
            let mut x = Vec::new();
            if free_shape[0] {
                x.push(g);
            }
            if free_shape[1] {
                x.push(e);
            }
            if spring.exponent.is_none() {
                x.push(0.0);
            }
            let c = (&spring).cost(&x).unwrap_or(f64::INFINITY);
            if c < best {
                best = c;
                x0 = x;
            }
        }
    }

    let mut iterations = 0;
    let mut status = Status::Converged;
    let mut termination = "nothing to search: every shape parameter is fixed".to_string();
    let mut x = x0;
    if !x.is_empty() {
        // A restart from the result gives the simplex back its size, the usual guard
        // against Nelder-Mead's premature collapse.
        for _ in 0..2 {
            let (xb, _, iters, reason) = nelder_mead(&spring, &x, settings)?;
            iterations += iters;
            x = xb;
            termination = reason.text().to_string();
            status = if reason == TerminationReason::SolverConverged {
                Status::Converged
            } else {
                Status::MaxIterations
            };
        }
    }
    let t = spring
        .trial(&x)
        .ok_or_else(|| OptimizeError::NoConvergedPoint {
            evaluations: spring.evaluations.get(),
            last: "no spring with k > 0 fits the record".into(),
        })?;
    // In range: k > 0 and alpha in [0, 1] by construction, gamma, eta >= 0, n >= 1.
    for (key, value) in [
        ("vehicle.stiffness", t.k),
        ("hysteresis.alpha", t.alpha),
        ("hysteresis.gamma", t.h.gamma),
        ("hysteresis.eta", t.h.eta),
        ("hysteresis.n", t.h.exponent),
    ] {
        params.set(key, value)?;
    }
    let z = hysteretic(&t.h, &record.deflection, settings).unwrap_or_default();
    let fitted_force: Vec<f64> = record
        .deflection
        .iter()
        .zip(&z)
        .map(|(q, z)| t.alpha * t.k * q + (1.0 - t.alpha) * t.k * z)
        .collect();
    let a = t.h.amplitude;
    let scaled = a.powf(t.h.exponent - 1.0);
    let parameters = SPRING_KEYS
        .iter()
        .map(|&k| (k, params.get(k).unwrap_or(f64::NAN)))
        .collect();
    Ok(FitResult {
        params,
        parameters,
        combinations: vec![
            ("alpha k", t.alpha * t.k),
            ("(1 - alpha) k A", (1.0 - t.alpha) * t.k * a),
            ("gamma A^(n-1)", t.h.gamma * scaled),
            ("eta A^(n-1)", t.h.eta * scaled),
        ],
        fixed,
        rms_residual: (t.sse / n as f64).sqrt(),
        fitted_force,
        note: format!(
            "hysteresis.A is not identifiable from force alone (z -> c z maps A, (1 - alpha) \
             k, gamma, eta to c A, (1 - alpha) k / c, gamma c^(1-n), eta c^(1-n) with the \
             same force): it is fixed at {a} (--fix hysteresis.A=VALUE to change it); the \
             record determines alpha k, (1 - alpha) k A, gamma A^(n-1), eta A^(n-1) and n"
        ),
        report: Report {
            status,
            iterations,
            evaluations: spring.evaluations.get(),
            termination,
        },
    })
}
