//! One design point by the covariance method: equivalent linearization iterated with the
//! optimal controller and the stationary covariance (docs/model.md sections 7-9).

use nalgebra::DMatrix;
use ridelab_solver::{
    care_lyap, lyap, CareSettings, Kernel, LyapSettings, NoStabilizingCause, SolverError,
};

use crate::linearization::{algebraic_c_h, equivalent, Equivalent, Moments};
use crate::params::{Control, ModelKind, Params};
use crate::system::{state, System, STATES};
use crate::ModelError;

/// Settings of the fixed-point iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Largest relative change of c_eq, c_h, k_h at which the iteration has converged
    /// (default 1e-10).
    pub tolerance: f64,
    /// Iteration limit (default 200).
    pub max_iterations: usize,
    /// Relaxation factor in (0, 1]: the plain update is `w new + (1 - w) old` (default 1,
    /// no relaxation), and `w` is the mixing factor of its Anderson acceleration. Whenever
    /// the change grows from one pass to the next the factor is halved, down to 1/16, and
    /// the acceleration starts afresh.
    pub relaxation: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 200,
            relaxation: 1.0,
        }
    }
}

impl Settings {
    fn validate(&self) -> Result<(), ModelError> {
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return Err(ModelError::InvalidSetting {
                name: "tolerance",
                value: self.tolerance,
                expected: "a finite tolerance > 0",
            });
        }
        if self.max_iterations == 0 {
            return Err(ModelError::InvalidSetting {
                name: "max_iterations",
                value: 0.0,
                expected: "at least one iteration",
            });
        }
        if !(self.relaxation > 0.0 && self.relaxation <= 1.0) {
            return Err(ModelError::InvalidSetting {
                name: "relaxation",
                value: self.relaxation,
                expected: "a factor in (0, 1]",
            });
        }
        Ok(())
    }
}

/// How the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The relative change fell below the tolerance.
    Converged,
    /// The iteration limit was reached first: the result is not a fixed point.
    MaxIterations,
}

/// The iteration's record.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationReport {
    pub status: Status,
    /// Passes through F -> (Riccati) -> Lyapunov -> coefficients.
    pub iterations: usize,
    /// The relative change of the coefficients after each pass.
    pub history: Vec<f64>,
    /// For an iteration that did not converge: the coefficient (`c_eq`, `c_h` or `k_h`)
    /// whose relative change was the largest in the last pass.
    pub unsettled: Option<&'static str>,
}

impl IterationReport {
    pub fn converged(&self) -> bool {
        self.status == Status::Converged
    }

    /// The last relative change (0 for the linear model, which needs no iteration).
    pub fn last_change(&self) -> f64 {
        self.history.last().copied().unwrap_or(0.0)
    }

    /// Why the iteration did not converge, naming the coefficient that did not settle and
    /// the parameters that drive it; `None` when it converged.
    pub fn reason(&self) -> Option<String> {
        if self.converged() {
            return None;
        }
        let what = self.unsettled.unwrap_or("the coefficients");
        let keys = match what {
            "c_eq" => "vehicle.quadratic_damping",
            "c_h" => "hysteresis.eta, hysteresis.gamma, hysteresis.A, hysteresis.n",
            "k_h" => "hysteresis.gamma, hysteresis.eta, hysteresis.n",
            _ => "the hysteresis and damping parameters",
        };
        Some(format!(
            "{what} (set by {keys}) still changed by {:e} relative in the last of {} passes",
            self.last_change(),
            self.iterations
        ))
    }
}

/// The performance measures of docs/model.md section 9.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// E[y1''^2], (m/s^2)^2: ride comfort.
    pub j1: f64,
    /// E[q^2], m^2: suspension stroke.
    pub j2: f64,
    /// E[(y2 - h)^2], m^2: road holding.
    pub j3: f64,
    /// E[u^2], N^2: control effort.
    pub j4: f64,
    /// rho1 J1 + rho2 J2 + rho3 J3 + rho4 J4.
    pub j: f64,
}

impl Metrics {
    pub fn rms_acceleration(&self) -> f64 {
        self.j1.sqrt()
    }
    pub fn rms_stroke(&self) -> f64 {
        self.j2.sqrt()
    }
    pub fn rms_tyre_deflection(&self) -> f64 {
        self.j3.sqrt()
    }
    pub fn rms_control_force(&self) -> f64 {
        self.j4.sqrt()
    }
}

/// The result of one design point.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub control: Control,
    pub model: ModelKind,
    /// The parameters actually used (the linear model's have alpha = 1, c1 = 0).
    pub params: Params,
    /// The coefficients of the system that `gain` and `covariance` belong to.
    pub equivalent: Equivalent,
    /// The equivalent-linear system at the fixed point.
    pub system: System,
    /// `u = -gain . x` (zero for passive control).
    pub gain: [f64; STATES],
    /// The Riccati solution S (active control only).
    pub riccati: Option<DMatrix<f64>>,
    /// The stationary state covariance P.
    pub covariance: DMatrix<f64>,
    pub metrics: Metrics,
    pub report: IterationReport,
}

impl Evaluation {
    /// `F - G K`.
    pub fn closed_loop(&self) -> DMatrix<f64> {
        let k = DMatrix::from_row_slice(1, STATES, &self.gain);
        &self.system.f - &self.system.g * k
    }
}

/// Evaluates one design point.
///
/// # Errors
///
/// Invalid parameters or settings; a Riccati or Lyapunov solve that fails (no stabilizing
/// controller, an unstable equivalent system); coefficients that diverge. An iteration
/// that merely reaches its limit is not an error: its report says `MaxIterations`.
pub fn evaluate(
    params: &Params,
    control: Control,
    model: ModelKind,
    settings: &Settings,
) -> Result<Evaluation, ModelError> {
    params.validate(control)?;
    settings.validate()?;
    let p = match model {
        ModelKind::Linear => params.linear(),
        ModelKind::Nonlinear => *params,
    };
    let linear = p.hysteresis.alpha == 1.0 && p.vehicle.quadratic_damping == 0.0;
    // D Q_w D', the same for the start and every pass.
    let noise = System::noise_of(&p);
    // With gamma = 0 the Bouc-Wen element has no hysteresis: z' = q' (A - eta |z|^n) makes
    // z a function of q, and as q' is independent of q in a stationary Gaussian response,
    // k_h = n eta E[q' sgn(z) |z|^(n-1)] = 0 exactly. The equivalent z' = -c_h q' then
    // ties z = -c_h q: the combination z + c_h q is a mode at 0 that no noise excites
    // (docs/model.md section 7's trap). It is solved on the five states without z, and c_h is
    // the root of its own equation given sigma_q (`algebraic_c_h`), the fixed point of the
    // c_h iteration, which is strongly expansive when eta sigma_q >> 1.
    let algebraic = p.hysteresis.alpha < 1.0 && p.hysteresis.gamma == 0.0;

    // Start from the statistics of the linear passive model, with E[q'z] = 0 and
    // sigma_z = A sigma_q (docs/model.md section 8). With alpha = 1 the hysteretic state is
    // decoupled and kept as a stable, noise-free mode.
    let decoupled = Equivalent {
        c_eq: 0.0,
        c_h: 0.0,
        k_h: 1.0,
    };
    let mut eq = decoupled;
    if !linear {
        let p0 = covariance(&System::dynamics(&p.linear(), &decoupled), &noise)
            .map_err(|source| ModelError::Solver {
                stage: "Lyapunov equation of the linear passive start",
                iteration: 0,
                source,
            })?
            .p;
        // |z| never exceeds the Bouc-Wen ultimate value (A / (gamma + eta))^(1/n); capping
        // the guess there keeps a strongly hysteretic start (gamma sigma_z >> 1) from
        // giving a destabilizing c_h. At the paper's values the cap is 1.5 m and inactive.
        let h = &p.hysteresis;
        let ultimate = if h.gamma + h.eta > 0.0 {
            (h.amplitude / (h.gamma + h.eta)).powf(1.0 / h.exponent)
        } else {
            f64::INFINITY
        };
        let m0 = Moments {
            sigma_rate: rate_variance(&p0).sqrt(),
            sigma_z: (h.amplitude * stroke_variance(&p0).sqrt()).min(ultimate),
            cross: 0.0,
        };
        eq = equivalent(&p.vehicle, &p.hysteresis, &m0);
        if p.hysteresis.alpha == 1.0 {
            eq.c_h = decoupled.c_h;
            eq.k_h = decoupled.k_h;
        }
        if algebraic {
            eq.c_h = algebraic_c_h(&p.hysteresis, stroke_variance(&p0).sqrt());
            eq.k_h = 0.0;
        }
        // The start's coefficients can already leave the numbers (the Bouc-Wen moments of
        // a huge exponent n overflow); say so here rather than as a solver's NaN input.
        check_finite(&eq, 0)?;
    }

    let care_settings = CareSettings::default();
    let mut history = Vec::new();
    let mut riccati: Option<DMatrix<f64>> = None;
    let mut iteration = 0;
    let mut relaxation = settings.relaxation;
    let mut accelerator = Anderson::new(&eq);
    // The plain (relaxed) update that an accelerated point replaced: if the equivalent
    // system at the accelerated point cannot be solved, the iteration goes on from it.
    let mut fallback: Option<Equivalent> = None;
    let mut unsettled: Option<&'static str> = None;
    // While the coefficients still move by more than INEXACT_ABOVE per pass, the Riccati
    // equation gets one Newton step per pass from the previous pass's solution (its error
    // is then of the order of the square of the change, below what the pass changes
    // anyway); once they settle it is solved to rounding level, and only such a pass can
    // end the iteration.
    let inexact_settings = CareSettings {
        newton_max_iterations: 1,
        ..CareSettings::default()
    };
    // Set by an inexact pass whose change met the tolerance: the next pass, at the same
    // coefficients, is exact and decides. (Keyed on the change alone, a tolerance above
    // INEXACT_ABOVE made every confirming pass inexact again, and the loop never ended.)
    let mut confirm = false;
    loop {
        iteration += 1;
        if algebraic {
            eq.k_h = 0.0;
        }
        let inexact =
            !confirm && riccati.is_some() && history.last().is_some_and(|&c| c > INEXACT_ABOVE);
        confirm = false;
        let care_settings = if inexact {
            &inexact_settings
        } else {
            &care_settings
        };
        let solved = if algebraic {
            solve_pass_algebraic(&p, &eq, control, care_settings, riccati.as_ref(), iteration)
        } else {
            solve_pass(
                &p,
                &eq,
                control,
                &noise,
                care_settings,
                riccati.as_ref(),
                iteration,
            )
        };
        let Pass {
            sys,
            gain,
            riccati: s,
            cov,
        } = match (solved, fallback.take()) {
            (Ok(pass), _) => pass,
            (Err(_), Some(plain)) if iteration < settings.max_iterations => {
                accelerator.reset();
                eq = plain;
                continue;
            }
            (Err(e), _) => return Err(e),
        };
        let done = if linear {
            Some(Status::Converged)
        } else {
            let m = moments(&cov);
            let mut next = equivalent(&p.vehicle, &p.hysteresis, &m);
            if p.hysteresis.alpha == 1.0 {
                next.c_h = decoupled.c_h;
                next.k_h = decoupled.k_h;
            }
            if algebraic {
                next.c_h = algebraic_c_h(&p.hysteresis, stroke_variance(&cov).sqrt());
                next.k_h = 0.0;
            }
            check_finite(&next, iteration)?;
            let change = relative_change(&eq, &next);
            unsettled = Some(most_changed(&eq, &next));
            // An oscillating iteration (the change grows) is damped by halving the
            // relaxation factor, down to 1/16, and the acceleration starts afresh.
            if history.last().is_some_and(|&last| change > last) {
                relaxation = (0.5 * relaxation).max(1.0 / 16.0);
                accelerator.reset();
            }
            history.push(change);
            if change <= settings.tolerance && inexact {
                // A fixed point found with an inexact gain is confirmed by an exact pass,
                // if the limit leaves room for one.
                if iteration >= settings.max_iterations {
                    Some(Status::MaxIterations)
                } else {
                    confirm = true;
                    None
                }
            } else if change <= settings.tolerance {
                unsettled = None;
                Some(Status::Converged)
            } else if iteration >= settings.max_iterations {
                Some(Status::MaxIterations)
            } else {
                let w = relaxation;
                let plain = Equivalent {
                    c_eq: w * next.c_eq + (1.0 - w) * eq.c_eq,
                    c_h: w * next.c_h + (1.0 - w) * eq.c_h,
                    k_h: w * next.k_h + (1.0 - w) * eq.k_h,
                };
                eq = match accelerator.next(&eq, &next, w) {
                    Some(accelerated) => {
                        fallback = Some(plain);
                        accelerated
                    }
                    None => plain,
                };
                None
            }
        };
        riccati = s;
        if let Some(status) = done {
            let sys = sys.unwrap_or_else(|| System::new(&p, &eq));
            let mut k = [0.0; STATES];
            if let Some(gain) = gain {
                k.copy_from_slice(gain.as_slice());
            }
            if p.hysteresis.alpha == 1.0 {
                // z is decoupled from the dynamics and the cost: its gain is zero by
                // structure, not by rounding.
                k[state::Z] = 0.0;
            }
            let metrics = metrics(&sys, &p, &k, &cov);
            return Ok(Evaluation {
                control,
                model,
                params: p,
                equivalent: eq,
                system: sys,
                gain: k,
                riccati,
                covariance: cov,
                metrics,
                report: IterationReport {
                    status,
                    iterations: iteration,
                    history,
                    unsettled,
                },
            });
        }
    }
}

/// `Diverged` naming the first equivalent coefficient that is not a finite number.
fn check_finite(eq: &Equivalent, iteration: usize) -> Result<(), ModelError> {
    for (what, value) in [("c_eq", eq.c_eq), ("c_h", eq.c_h), ("k_h", eq.k_h)] {
        if !value.is_finite() {
            return Err(ModelError::Diverged {
                iteration,
                what,
                value,
            });
        }
    }
    Ok(())
}

/// The error of a failed solve in a pass: [`ModelError::Unstable`], with what makes the
/// equivalent-linear system unstable, when the solver found an unstable mode; otherwise
/// [`ModelError::Solver`].
fn solver_error(
    stage: &'static str,
    iteration: usize,
    p: &Params,
    eq: &Equivalent,
    source: SolverError,
) -> ModelError {
    let unstable = matches!(
        source,
        SolverError::NotStable { .. }
            | SolverError::NoStabilizingSolution {
                cause: NoStabilizingCause::Unstabilizable { .. }
            }
    );
    if !unstable {
        return ModelError::Solver {
            stage,
            iteration,
            source,
        };
    }
    let h = &p.hysteresis;
    let hint = if eq.k_h <= 0.0 {
        if h.eta > h.gamma {
            format!(
                "k_h <= 0, so the hysteretic variable z grows without bound; Bouc-Wen with \
                 hysteresis.eta = {} above hysteresis.gamma = {} is not dissipative (expected \
                 eta <= gamma)",
                h.eta, h.gamma
            )
        } else {
            "k_h <= 0, so the hysteretic variable z grows without bound (set by \
             hysteresis.gamma, hysteresis.eta, hysteresis.n)"
                .to_string()
        }
    } else if eq.c_h > 0.0 {
        format!(
            "c_h > 0, so the hysteretic part of the spring pushes with the deflection \
             instead of against it (a negative stiffness (1 - alpha) k c_h = {:.4e} N/m \
             against the elastic alpha k = {:.4e} N/m); hysteresis.eta = {} is large against \
             hysteresis.gamma = {} and hysteresis.A = {}",
            (1.0 - h.alpha) * p.vehicle.stiffness * eq.c_h,
            h.alpha * p.vehicle.stiffness,
            h.eta,
            h.gamma,
            h.amplitude
        )
    } else {
        "a mode of the suspension with these equivalent coefficients is unstable".to_string()
    };
    ModelError::Unstable {
        stage,
        iteration,
        c_eq: eq.c_eq,
        c_h: eq.c_h,
        k_h: eq.k_h,
        hint,
        source: Box::new(source),
    }
}

/// The change per pass above which the Riccati equation is solved inexactly (one Newton
/// step from the previous pass's solution).
const INEXACT_ABOVE: f64 = 1e-7;

/// What one pass computes.
struct Pass {
    /// The system of the pass; a passive pass builds only F, and the system is assembled
    /// once, for the result.
    sys: Option<System>,
    /// The gain of an active pass.
    gain: Option<DMatrix<f64>>,
    riccati: Option<DMatrix<f64>>,
    cov: DMatrix<f64>,
}

/// The stationary covariance of a passive pass: the direct (Kronecker) kernel, which skips
/// the Schur form; the solver's Schur path decides whenever it cannot certify its answer.
fn covariance(f: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<ridelab_solver::Lyap, SolverError> {
    let settings = LyapSettings {
        kernel: Kernel::Direct,
        ..LyapSettings::default()
    };
    lyap(f, w, &settings)
}

/// One pass: the equivalent-linear system for `eq`, its gain (active: the Riccati solution,
/// warm-started from `riccati`) and the stationary covariance.
fn solve_pass(
    p: &Params,
    eq: &Equivalent,
    control: Control,
    noise: &DMatrix<f64>,
    care_settings: &CareSettings,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<Pass, ModelError> {
    match control {
        Control::Passive => {
            let cov = covariance(&System::dynamics(p, eq), noise)
                .map_err(|source| solver_error("Lyapunov equation", iteration, p, eq, source))?
                .p;
            Ok(Pass {
                sys: None,
                gain: None,
                riccati: None,
                cov,
            })
        }
        Control::Active => {
            let sys = System::new(p, eq);
            // The Riccati solution and the covariance of its closed loop, on one Schur form
            // of the closed loop.
            let (sol, cov) = care_lyap(
                &sys.f,
                &sys.g,
                &sys.a,
                &sys.b,
                Some(&sys.n),
                noise,
                &CareSettings {
                    warm_start: riccati.cloned(),
                    ..care_settings.clone()
                },
            )
            .map_err(|source| {
                solver_error(
                    "Riccati equation and closed-loop covariance",
                    iteration,
                    p,
                    eq,
                    source,
                )
            })?;
            Ok(Pass {
                sys: Some(sys),
                gain: Some(sol.k),
                riccati: Some(sol.x),
                cov: cov.p,
            })
        }
    }
}

/// [`solve_pass`] for a non-hysteretic Bouc-Wen element (gamma = 0, k_h = 0), on the
/// states `x5 = [y1, y1', y2, y2', h]` with `z = -c_h q`: `x = T x5`, `x5 = L x`, and the
/// subspace `x = T x5` is invariant, so `F5 = L F T`, `G5 = L G`, the weights `T' A T`,
/// `T' N`, and back `P = T P5 T'`, `K = K5 L` (no gain on z), `S = L' S5 L`.
fn solve_pass_algebraic(
    p: &Params,
    eq: &Equivalent,
    control: Control,
    care_settings: &CareSettings,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<Pass, ModelError> {
    use state::{H, Y1, Y1_RATE, Y2, Y2_RATE, Z};
    const KEPT: [usize; 5] = [Y1, Y1_RATE, Y2, Y2_RATE, H];
    let sys = System::new(p, eq);
    let mut t = DMatrix::<f64>::zeros(STATES, 5);
    let mut l = DMatrix::<f64>::zeros(5, STATES);
    for (i, &k) in KEPT.iter().enumerate() {
        t[(k, i)] = 1.0;
        l[(i, k)] = 1.0;
    }
    t[(Z, 0)] = -eq.c_h;
    t[(Z, 2)] = eq.c_h;
    let f5 = &l * &sys.f * &t;
    let g5 = &l * &sys.g;
    let w5 = &l * sys.noise() * l.transpose();
    let (gain, s, cov5) = match control {
        Control::Passive => {
            let cov5 = covariance(&f5, &w5)
                .map_err(|source| ModelError::Solver {
                    stage: "Lyapunov equation (gamma = 0: z = -c_h q eliminated)",
                    iteration,
                    source,
                })?
                .p;
            (None, None, cov5)
        }
        Control::Active => {
            let a5 = t.transpose() * &sys.a * &t;
            let n5 = t.transpose() * &sys.n;
            let start = riccati.map(|s| t.transpose() * s * &t);
            let (sol, cov) = care_lyap(
                &f5,
                &g5,
                &a5,
                &sys.b,
                Some(&n5),
                &w5,
                &CareSettings {
                    warm_start: start,
                    ..care_settings.clone()
                },
            )
            .map_err(|source| ModelError::Solver {
                stage: "Riccati equation and closed-loop covariance (gamma = 0: z = -c_h q \
                        eliminated)",
                iteration,
                source,
            })?;
            let s6 = l.transpose() * &sol.x * &l;
            (Some(&sol.k * &l), Some(s6), cov.p)
        }
    };
    let mut cov = &t * cov5 * t.transpose();
    cov = (&cov + cov.transpose()) * 0.5;
    Ok(Pass {
        sys: Some(sys),
        gain,
        riccati: s,
        cov,
    })
}

/// Anderson acceleration (type II, depth [`Anderson::DEPTH`]) of the fixed point
/// `x = g(x)` in the three coefficients, each scaled by its starting magnitude: the next
/// point is `x + w f - (dX + w dF) c` with `f = g(x) - x` and `c` the least-squares
/// coefficients of `f` in the differences `dF` of the last residuals. The iteration's
/// linear rate (about 0.04 per pass at the paper's values) becomes superlinear; the
/// fixed point and the stopping test (`|g(x) - x|` relative) are unchanged.
///
/// ## Reference
///
/// - D. G. Anderson, "Iterative procedures for nonlinear integral equations", J. ACM
///   12(4), 1965.
/// - H. F. Walker and P. Ni, "Anderson acceleration for fixed-point iterations", SIAM J.
///   Numer. Anal. 49(4), 2011.
struct Anderson {
    scale: [f64; 3],
    x: Vec<[f64; 3]>,
    f: Vec<[f64; 3]>,
}

impl Anderson {
    /// Residual differences kept (the problem has three unknowns).
    const DEPTH: usize = 3;

    fn new(start: &Equivalent) -> Self {
        let scale = [start.c_eq, start.c_h, start.k_h].map(|v| v.abs().max(1e-300));
        Self {
            scale,
            x: Vec::with_capacity(Self::DEPTH + 1),
            f: Vec::with_capacity(Self::DEPTH + 1),
        }
    }

    fn reset(&mut self) {
        self.x.clear();
        self.f.clear();
    }

    /// The accelerated next point, or `None` while there is no history (or the history
    /// is degenerate): then the plain relaxed step is the next point.
    fn next(&mut self, x: &Equivalent, g: &Equivalent, w: f64) -> Option<Equivalent> {
        let xv = [x.c_eq, x.c_h, x.k_h];
        let gv = [g.c_eq, g.c_h, g.k_h];
        let xs: [f64; 3] = std::array::from_fn(|i| xv[i] / self.scale[i]);
        let fs: [f64; 3] = std::array::from_fn(|i| (gv[i] - xv[i]) / self.scale[i]);
        if self.x.len() > Self::DEPTH {
            self.x.remove(0);
            self.f.remove(0);
        }
        self.x.push(xs);
        self.f.push(fs);
        let m = self.x.len() - 1;
        if m == 0 {
            return None;
        }
        // Fixed-size arrays (m <= DEPTH): nothing is allocated per pass.
        let differences = |v: &[[f64; 3]]| -> [[f64; 3]; Self::DEPTH] {
            std::array::from_fn(|j| {
                std::array::from_fn(|i| if j < m { v[j + 1][i] - v[j][i] } else { 0.0 })
            })
        };
        let df = differences(&self.f);
        let dx = differences(&self.x);
        // min |f - dF c| by modified Gram-Schmidt on the columns of dF, newest first; a
        // column (nearly) in the span of the newer ones is dropped.
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let mut q = [[0.0_f64; 3]; Self::DEPTH];
        let mut r = [[0.0_f64; 3]; 3];
        let mut kept = [0usize; Self::DEPTH];
        let mut kk = 0;
        for j in (0..m).rev() {
            let mut v = df[j];
            let norm0 = dot(&v, &v).sqrt();
            let mut coeffs = [0.0; 3];
            for (k, qk) in q[..kk].iter().enumerate() {
                let h = dot(qk, &v);
                coeffs[k] = h;
                for i in 0..3 {
                    v[i] -= h * qk[i];
                }
            }
            let norm = dot(&v, &v).sqrt();
            if norm0 == 0.0 || norm <= 1e-8 * norm0 {
                continue;
            }
            let col = kk;
            for (k, c) in coeffs.iter().enumerate().take(col) {
                r[k][col] = *c;
            }
            r[col][col] = norm;
            q[col] = v.map(|x| x / norm);
            kept[col] = j;
            kk += 1;
        }
        if kk == 0 {
            return None;
        }
        let mut c_kept = [0.0; 3];
        for row in (0..kk).rev() {
            let mut v = dot(&q[row], &fs);
            for col in (row + 1)..kk {
                v -= r[row][col] * c_kept[col];
            }
            c_kept[row] = v / r[row][row];
        }
        let mut c = [0.0; Self::DEPTH];
        for (k, &j) in kept[..kk].iter().enumerate() {
            c[j] = c_kept[k];
        }
        let mut next = [0.0; 3];
        for i in 0..3 {
            let mut v = xs[i] + w * fs[i];
            for j in 0..m {
                v -= (dx[j][i] + w * df[j][i]) * c[j];
            }
            next[i] = v * self.scale[i];
        }
        if !next.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Equivalent {
            c_eq: next[0],
            c_h: next[1],
            k_h: next[2],
        })
    }
}

/// sigma_q'^2 = P22 - 2 P24 + P44.
fn rate_variance(p: &DMatrix<f64>) -> f64 {
    use state::{Y1_RATE, Y2_RATE};
    (p[(Y1_RATE, Y1_RATE)] - 2.0 * p[(Y1_RATE, Y2_RATE)] + p[(Y2_RATE, Y2_RATE)]).max(0.0)
}

/// sigma_q^2 = P11 - 2 P13 + P33.
fn stroke_variance(p: &DMatrix<f64>) -> f64 {
    use state::{Y1, Y2};
    (p[(Y1, Y1)] - 2.0 * p[(Y1, Y2)] + p[(Y2, Y2)]).max(0.0)
}

/// The moments that drive the linearization, from the state covariance.
pub fn moments(p: &DMatrix<f64>) -> Moments {
    use state::{Y1_RATE, Y2_RATE, Z};
    Moments {
        sigma_rate: rate_variance(p).sqrt(),
        sigma_z: p[(Z, Z)].max(0.0).sqrt(),
        cross: p[(Y1_RATE, Z)] - p[(Y2_RATE, Z)],
    }
}

/// The name of the coefficient with the largest relative change.
fn most_changed(old: &Equivalent, new: &Equivalent) -> &'static str {
    let rel = |o: f64, n: f64| {
        let d = (n - o).abs();
        if d == 0.0 {
            0.0
        } else {
            d / n.abs().max(o.abs())
        }
    };
    [
        ("c_eq", rel(old.c_eq, new.c_eq)),
        ("c_h", rel(old.c_h, new.c_h)),
        ("k_h", rel(old.k_h, new.k_h)),
    ]
    .into_iter()
    .max_by(|a, b| a.1.total_cmp(&b.1))
    .map_or("c_eq", |(name, _)| name)
}

/// The largest relative change of the three coefficients.
fn relative_change(old: &Equivalent, new: &Equivalent) -> f64 {
    [(old.c_eq, new.c_eq), (old.c_h, new.c_h), (old.k_h, new.k_h)]
        .iter()
        .map(|&(o, n)| {
            let d = (n - o).abs();
            if d == 0.0 {
                0.0
            } else {
                d / n.abs().max(o.abs())
            }
        })
        .fold(0.0, f64::max)
}

/// J1-J4 and J from the covariance (docs/model.md section 9).
pub fn metrics(sys: &System, p: &Params, gain: &[f64; STATES], cov: &DMatrix<f64>) -> Metrics {
    let quad = |v: &[f64]| -> f64 {
        let mut s = 0.0;
        for i in 0..STATES {
            for j in 0..STATES {
                s += v[i] * cov[(i, j)] * v[j];
            }
        }
        s.max(0.0)
    };
    let m = p.vehicle.sprung_mass;
    let acc: Vec<f64> = (0..STATES).map(|i| sys.f_row[i] - gain[i] / m).collect();
    let j1 = quad(&acc);
    let j2 = quad(sys.e_q.as_slice());
    let j3 = quad(sys.e_t.as_slice());
    let j4 = quad(gain);
    let w = &p.weights;
    Metrics {
        j1,
        j2,
        j3,
        j4,
        j: w.rho1 * j1 + w.rho2 * j2 + w.rho3 * j3 + w.rho4 * j4,
    }
}

impl Evaluation {
    /// The scalar results under their output names (the keys of `ridelab eval --json` and
    /// the columns of `results.csv`), in a fixed order. Coefficients that do not exist for
    /// the linear model (c_h, k_h: the hysteretic state is decoupled) are `None`.
    pub fn named_values(&self) -> Vec<(&'static str, Option<f64>)> {
        let m = &self.metrics;
        let hysteretic = self.params.hysteresis.alpha < 1.0;
        vec![
            ("velocity", Some(self.params.road.velocity)),
            ("rms_acceleration", Some(m.rms_acceleration())),
            ("rms_stroke", Some(m.rms_stroke())),
            ("rms_tyre_deflection", Some(m.rms_tyre_deflection())),
            ("rms_control_force", Some(m.rms_control_force())),
            ("J1", Some(m.j1)),
            ("J2", Some(m.j2)),
            ("J3", Some(m.j3)),
            ("J4", Some(m.j4)),
            ("J", Some(m.j)),
            ("c_eq", Some(self.equivalent.c_eq)),
            ("c_h", hysteretic.then_some(self.equivalent.c_h)),
            ("k_h", hysteretic.then_some(self.equivalent.k_h)),
        ]
    }
}
