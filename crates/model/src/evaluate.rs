//! One design point by the covariance method: equivalent linearization iterated with the
//! optimal controller and the stationary covariance (docs/model.md sections 7-9).

use nalgebra::DMatrix;
use ridelab_solver::{
    care_lyap, care_lyap_from, lyap_in, CareSettings, Kernel, LyapSettings, NoStabilizingCause,
    SolverError, Workspace,
};

use crate::anderson::{Anderson, Secants};
use crate::constrained::{self, DualFailure, Limits, Method, Multipliers};
use crate::iso::FILTER_STATES;
use crate::linearization::{algebraic_c_h, equivalent, Equivalent, Moments};
use crate::params::{Comfort, Control, ModelKind, Params, PARAMETERS};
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
    /// The coefficients settled, but a Riccati or Lyapunov solve of the pass that decided
    /// was not accurate to its tolerance ([`IterationReport::solver`] says how far): the
    /// result is flagged, not a trusted fixed point.
    Inaccurate,
}

/// The solver's word on the pass that decided an evaluation: the worst status and the
/// largest relative residual of its Riccati and Lyapunov solves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverReport {
    pub status: ridelab_solver::Status,
    pub residual: f64,
}

impl SolverReport {
    /// The worse of two reports: a status other than `Converged` wins, then the larger
    /// residual.
    fn worst(self, other: SolverReport) -> SolverReport {
        use ridelab_solver::Status::Converged;
        let status = if self.status != Converged {
            self.status
        } else {
            other.status
        };
        SolverReport {
            status,
            residual: self.residual.max(other.residual),
        }
    }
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
    /// The solves of the pass that decided.
    pub solver: SolverReport,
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
        if self.status == Status::Inaccurate {
            return Some(format!(
                "the coefficients settled, but a Riccati or Lyapunov solve of the last pass \
                 was {:?} (relative residual {:e})",
                self.solver.status, self.solver.residual
            ));
        }
        let what = self.unsettled.unwrap_or("the coefficients");
        let keys = keys_of(what);
        Some(format!(
            "{what} (set by {keys}) still changed by {:e} relative in the last of {} passes",
            self.last_change(),
            self.iterations
        ))
    }
}

/// The parameters that set an equivalent coefficient (`c_eq`, `c_h` or `k_h`).
pub(crate) fn keys_of(coefficient: &str) -> &'static str {
    match coefficient {
        "c_eq" => "vehicle.quadratic_damping",
        "c_h" => "hysteresis.eta, hysteresis.gamma, hysteresis.A, hysteresis.n",
        "k_h" => "hysteresis.gamma, hysteresis.eta, hysteresis.n",
        "the performance measures" | "the gain" | "the covariance" | "the Riccati solution" => {
            "the vehicle, road and weight parameters"
        }
        _ => "the hysteresis and damping parameters",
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
    /// `u = -gain . x` (zero for passive control); a frequency-shaped design adds
    /// `- filter_gain . x_f`.
    pub gain: [f64; STATES],
    /// The gain on the Wk filter's states `x_f` of a frequency-shaped design
    /// (`weights.comfort = iso2631`), which runs the filter itself; `None` otherwise.
    pub filter_gain: Option<[f64; FILTER_STATES]>,
    /// The Riccati solution S (active control only; for a frequency-shaped design over
    /// `[x, x_f]`).
    pub riccati: Option<DMatrix<f64>>,
    /// The stationary state covariance P (for a frequency-shaped design over `[x, x_f]`:
    /// the six vehicle states first, then the filter's eight).
    pub covariance: DMatrix<f64>,
    pub metrics: Metrics,
    /// The outputs ride engineers report ([`crate::iso`]).
    pub iso: Iso,
    pub report: IterationReport,
    /// The iteration's last secants, which a neighbouring design's iteration starts from.
    pub(crate) secants: Secants,
}

/// ISO 2631-1 weighted comfort and road holding as dynamic tyre load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso {
    /// E[a_w^2], (m/s^2)^2: the sprung-mass acceleration weighted by Wk.
    pub weighted_acceleration_variance: f64,
    /// RMS dynamic tyre force k_t sqrt(E[(y2 - h)^2]) over the static wheel load (M + m) g.
    pub dynamic_load_ratio: f64,
    /// P(dynamic tyre force < -(M + m) g) for a Gaussian response: Phi(-1 / ratio).
    pub lift_off_probability: f64,
}

impl Iso {
    /// The RMS weighted acceleration, m/s^2.
    pub fn rms_weighted_acceleration(&self) -> f64 {
        self.weighted_acceleration_variance.sqrt()
    }
}

/// The ISO outputs of a converged design: the weighted acceleration from the closed loop
/// augmented with Wk (on the five states of [`reduction`] where z is decoupled or
/// algebraic, so that the loop is stable), the load ratio from J3.
fn iso_outputs(
    p: &Params,
    regime: Regime,
    eq: &Equivalent,
    e: &Evaluation,
    weighted: Option<f64>,
) -> Result<Iso, ModelError> {
    let (sys, k, cov, j3) = (&e.system, &e.gain, &e.covariance, e.metrics.j3);
    let m = p.vehicle.sprung_mass;
    let acc: [f64; STATES] = std::array::from_fn(|i| sys.f_row[i] - k[i] / m);
    // F - G K, as `Evaluation::closed_loop` forms it.
    let closed: [[f64; STATES]; STATES] =
        std::array::from_fn(|r| std::array::from_fn(|c| sys.f[(r, c)] - sys.g[(r, 0)] * k[c]));
    let variance = match (weighted, reduction_basis(regime, eq)) {
        (Some(v), _) => Ok(v),
        // x = T x_r holds the response: P = T P_r T' with P_r = L P L' (L selects the
        // kept states).
        (None, Some(t)) => {
            const R: usize = REDUCED_STATES;
            let a: [[f64; R]; R] = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    let row = &closed[KEPT[i]];
                    let mut s = 0.0;
                    for (r, tr) in t.iter().enumerate() {
                        s += row[r] * tr[j];
                    }
                    s
                })
            });
            let pr: [[f64; R]; R] =
                std::array::from_fn(|i| std::array::from_fn(|j| cov[(KEPT[i], KEPT[j])]));
            let c: [f64; R] = std::array::from_fn(|j| {
                let mut s = 0.0;
                for (i, ti) in t.iter().enumerate() {
                    s += acc[i] * ti[j];
                }
                s
            });
            crate::iso::weighted_variance_of(&a, &pr, &c)
        }
        (None, None) => {
            let pc: [[f64; STATES]; STATES] =
                std::array::from_fn(|r| std::array::from_fn(|c| cov[(r, c)]));
            crate::iso::weighted_variance_of(&closed, &pc, &acc)
        }
    }
    .map_err(|source| ModelError::Solver {
        stage: "Lyapunov equation of the closed loop with the ISO 2631 weighting",
        iteration: 0,
        source,
    })?;
    let static_load = (p.vehicle.sprung_mass + p.vehicle.unsprung_mass) * crate::iso::GRAVITY;
    let ratio = p.vehicle.tyre_stiffness * j3.sqrt() / static_load;
    let lift_off = if ratio > 0.0 {
        crate::iso::normal_cdf(-1.0 / ratio)
    } else {
        0.0
    };
    Ok(Iso {
        weighted_acceleration_variance: variance,
        dynamic_load_ratio: ratio,
        lift_off_probability: lift_off,
    })
}

impl Evaluation {
    /// `F - G K`: the closed loop whose stationary covariance is [`Evaluation::covariance`]
    /// (for a frequency-shaped design the loop of `[x, x_f]`, plant and filter).
    pub fn closed_loop(&self) -> DMatrix<f64> {
        match &self.filter_gain {
            None => {
                let k = DMatrix::from_row_slice(1, STATES, &self.gain);
                &self.system.f - &self.system.g * k
            }
            Some(_) => {
                let (a, g, _) = self.shaped_plant();
                let k = DMatrix::from_row_slice(1, a.nrows(), &self.full_gain());
                a - g * k
            }
        }
    }

    /// The gain over the state of [`Evaluation::covariance`] (`u = -K x`).
    pub fn full_gain(&self) -> Vec<f64> {
        let mut k = self.gain.to_vec();
        if let Some(f) = &self.filter_gain {
            k.extend_from_slice(f);
        }
        k
    }

    /// The plant augmented with Wk driven by the acceleration `f x + u / M`.
    fn shaped_plant(&self) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
        crate::iso::shaped_plant(
            &self.system.f,
            &self.system.g,
            self.system.f_row.as_slice(),
            1.0 / self.params.vehicle.sprung_mass,
        )
    }

    /// The closed loop augmented with Wk (for a design that does not run the filter, the
    /// filter driven by the loop's acceleration): the matrix, the noise intensity and the
    /// output rows over its state, `[x, x_f]`. Every second-order output of the design
    /// (covariance, PSD, transient) is a quadratic form of this loop.
    pub fn weighted_loop(&self) -> WeightedLoop {
        let m = self.params.vehicle.sprung_mass;
        let n = STATES + FILTER_STATES;
        let k = self.full_gain();
        let (a, weighted) = match &self.filter_gain {
            Some(_) => {
                let (a, g, weighted) = self.shaped_plant();
                let kr = DMatrix::from_row_slice(1, n, &k);
                (a - g * kr, weighted)
            }
            None => {
                let acc: Vec<f64> = (0..STATES)
                    .map(|i| self.system.f_row[i] - self.gain[i] / m)
                    .collect();
                let (a, _, weighted) = crate::iso::shaped_plant(
                    &self.closed_loop(),
                    &DMatrix::zeros(STATES, 1),
                    &acc,
                    0.0,
                );
                (a, weighted)
            }
        };
        let padded = |row: &[f64]| {
            let mut v = row.to_vec();
            v.resize(n, 0.0);
            v
        };
        let mut control = padded(&k);
        control.iter_mut().for_each(|v| *v = -*v);
        let acceleration: Vec<f64> = (0..n)
            .map(|i| if i < STATES { self.system.f_row[i] } else { 0.0 } + control[i] / m)
            .collect();
        let mut noise = DMatrix::zeros(n, n);
        noise[(state::H, state::H)] = self.system.q_w;
        WeightedLoop {
            a,
            noise,
            acceleration,
            stroke: padded(self.system.e_q.as_slice()),
            tyre_deflection: padded(self.system.e_t.as_slice()),
            control,
            weighted_acceleration: weighted,
        }
    }
}

/// A closed loop augmented with the Wk filter ([`Evaluation::weighted_loop`]):
/// `x' = a x + noise` on `[x, x_f]`, and its outputs as rows over that state.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightedLoop {
    pub a: DMatrix<f64>,
    /// The noise intensity (the road state's `Q_w`).
    pub noise: DMatrix<f64>,
    /// `y1''`, m/s^2.
    pub acceleration: Vec<f64>,
    /// `q`, m.
    pub stroke: Vec<f64>,
    /// `y2 - h`, m.
    pub tyre_deflection: Vec<f64>,
    /// `u`, N.
    pub control: Vec<f64>,
    /// `a_w`, m/s^2.
    pub weighted_acceleration: Vec<f64>,
}

/// Which form of the equivalent-linear system a design point iterates (docs/model.md
/// sections 3, 5 and 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Regime {
    /// `alpha = 1` and `c1 = 0`: the linear model, one pass and no iteration.
    Linear,
    /// `alpha = 1`, `c1 > 0`: the hysteretic state is decoupled from the dynamics and kept
    /// as a stable, noise-free mode (`c_h = 0`, `k_h = 1`); only `c_eq` iterates.
    Decoupled,
    /// `alpha < 1`, `gamma = 0`: the Bouc-Wen element has no hysteresis, `z = -c_h q`
    /// algebraically; solved on the five states without z, with `k_h = 0`.
    Algebraic,
    /// `alpha < 1`, `gamma > 0`: all three coefficients iterate on six states.
    Hysteretic,
}

/// The coefficients of the decoupled hysteretic state (`alpha = 1`).
const DECOUPLED: Equivalent = Equivalent {
    c_eq: 0.0,
    c_h: 0.0,
    k_h: 1.0,
};

impl Regime {
    fn of(p: &Params) -> Self {
        let h = &p.hysteresis;
        if h.alpha == 1.0 && p.vehicle.quadratic_damping == 0.0 {
            Self::Linear
        } else if h.alpha == 1.0 {
            Self::Decoupled
        } else if h.gamma == 0.0 {
            // With gamma = 0, z' = q' (A - eta |z|^n) makes z a function of q, and as q'
            // is independent of q in a stationary Gaussian response,
            // k_h = n eta E[q' sgn(z) |z|^(n-1)] = 0 exactly. The equivalent z' = -c_h q'
            // then ties z = -c_h q: the combination z + c_h q is a mode at 0 that no noise
            // excites (docs/model.md section 7's trap). c_h is the root of its own equation
            // given sigma_q (`algebraic_c_h`), the fixed point of the c_h iteration, which
            // is strongly expansive when eta sigma_q >> 1.
            Self::Algebraic
        } else {
            Self::Hysteretic
        }
    }

    /// The equivalent coefficients of the moments `m` (of a covariance whose stroke
    /// variance is `stroke`), with the coefficients this regime fixes.
    fn coefficients(self, p: &Params, m: &Moments, stroke: f64) -> Equivalent {
        let mut eq = equivalent(&p.vehicle, &p.hysteresis, m);
        self.pin(&mut eq, p, stroke);
        eq
    }

    /// Sets the coefficients this regime fixes (after an accelerated step, too).
    fn pin(self, eq: &mut Equivalent, p: &Params, stroke: f64) {
        match self {
            Self::Linear | Self::Decoupled => {
                eq.c_h = DECOUPLED.c_h;
                eq.k_h = DECOUPLED.k_h;
            }
            Self::Algebraic => {
                eq.c_h = algebraic_c_h(&p.hysteresis, stroke.sqrt());
                eq.k_h = 0.0;
            }
            Self::Hysteretic => {}
        }
    }
}

/// The coefficients the iteration starts from: those of the statistics of the linear
/// passive model, with `E[q'z] = 0` and `sigma_z = A sigma_q` (docs/model.md section 8).
fn start(p: &Params, regime: Regime, noise: &DMatrix<f64>) -> Result<Equivalent, ModelError> {
    if regime == Regime::Linear {
        return Ok(DECOUPLED);
    }
    let p0 = covariance(
        &System::dynamics(&p.linear(), &DECOUPLED),
        noise,
        &mut Workspace::new(),
    )
    .map_err(|source| {
        let e = ModelError::Solver {
            stage: "Lyapunov equation of the linear passive start",
            iteration: 0,
            source,
        };
        out_of_scale_or(e, &p.linear(), &DECOUPLED, Control::Passive)
    })?
    .p;
    // |z| never exceeds the Bouc-Wen ultimate value (A / (gamma + eta))^(1/n); capping the
    // guess there keeps a strongly hysteretic start (gamma sigma_z >> 1) from giving a
    // destabilizing c_h. At the paper's values the cap is 1.5 m and inactive.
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
    let eq = regime.coefficients(p, &m0, stroke_variance(&p0));
    // The start's coefficients can already leave the numbers (the Bouc-Wen moments of a
    // huge exponent n overflow); say so here rather than as a solver's NaN input.
    check_finite(&eq, 0)?;
    Ok(eq)
}

/// Evaluates one design point.
///
/// # Errors
///
/// Invalid parameters or settings; parameters out of the scales the solvers resolve
/// ([`crate::scale`]: `OutOfScale`, before any solve, or when a pass fails with equivalent
/// coefficients out of scale); a Riccati or Lyapunov solve that fails (no stabilizing
/// controller, an unstable equivalent system); coefficients that diverge; results that
/// leave the floating-point range (`OutOfScale` for a performance index that overflows). An
/// iteration that merely reaches its limit is not an error: its report says
/// `MaxIterations`. Every number of an `Ok` is finite.
pub fn evaluate(
    params: &Params,
    control: Control,
    model: ModelKind,
    settings: &Settings,
) -> Result<Evaluation, ModelError> {
    iterate(params, control, model, settings, None, None, None).map(|(e, _)| e)
}

/// How far the design of a [`WarmStart`] may be from the point it starts: the largest
/// relative difference `|a - b| / max(|a|, |b|)` over the parameters the iteration depends
/// on (for passive control every parameter but the weights). On the shipped studies and on
/// finer sweeps of speed, weights, roughness and the ISO comfort weight, every start within
/// 0.32 ended within 1e-9 of the cold start's result, while from 0.32 on some reached
/// another fixed point, the iteration limit or an unstable system; 0.25 keeps a margin and
/// admits sweeps of 40 values over four decades (steps of 21%). Where the iteration
/// contracts slowly (alpha = 0.05 with n = 3) the two results can differ by up to 1e-7,
/// the accuracy that the tolerance on the change then gives.
pub const NEAR: f64 = 0.25;

/// How far apart the designs of a start *predicted* from four fixed points or more
/// ([`WarmStart::predicted`] of order 3 or more) may be: each from the next, and the
/// newest from the point it starts. A polynomial through evenly spaced fixed points errs
/// by about the step to the power of its order plus one, so at steps of up to 0.4 such a
/// start is within about 0.4^4 = 0.026 (in the measure of [`NEAR`]), far closer than a
/// neighbour's fixed point within [`NEAR`]. It admits the rows of a grid whose axis before
/// the last is coarser than 0.25 (the throughput study's rho3, 25 values over four
/// decades: steps of 0.319), so that a row's first point is predicted from the first
/// points of the rows before it instead of starting cold. On sweeps of each of 13
/// parameters in steps of 0.4 (three cases, along and across the rows) the results stayed
/// as close to a 1e-13 reference as the cold starts'. From two or three fixed points
/// (orders 1 and 2) at such steps the starts gained nothing (a row's first point took the
/// cold start's 5 passes from three; at one point of the hysteresis study's n = 1, 2, 3,
/// 7 passes from two against 5 cold), so those keep [`NEAR`].
pub const NEAR_PREDICTED: f64 = 0.4;

/// The lowest order of a predicted start that [`NEAR_PREDICTED`] applies to.
const NEAR_PREDICTED_ORDER: usize = 3;

/// The largest order of the polynomial extrapolation of [`WarmStart::predicted`]. On a
/// 4000-point cut of the throughput study (4 speeds, rho2 in 40 steps over four decades),
/// orders 3, 5, 7, 9 and 11 took 3.42, 3.02, 2.82, 2.78 and 2.82 passes per point (750, 689,
/// 647, 643 and 657 million instructions); beyond 7 the gain is within a percent, and the
/// weights, up to C(k + 1, (k + 1) / 2), amplify the fixed points' own errors.
pub const PREDICTION_ORDER: usize = 7;

/// The weights `w_j` of the values at `0..=k` (the oldest first) whose sum extrapolates the
/// polynomial of degree `k` through them to the index `k + 1`,
/// `w_j = (-1)^(k - j) C(k + 1, j)`, for `k = 1..=PREDICTION_ORDER` (row `k - 1`).
const EXTRAPOLATION: [[f64; PREDICTION_ORDER + 1]; PREDICTION_ORDER] = [
    [-1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, -3.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-1.0, 4.0, -6.0, 4.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, -5.0, 10.0, -10.0, 5.0, 0.0, 0.0, 0.0],
    [-1.0, 6.0, -15.0, 20.0, -15.0, 6.0, 0.0, 0.0],
    [1.0, -7.0, 21.0, -35.0, 35.0, -21.0, 7.0, 0.0],
    [-1.0, 8.0, -28.0, 56.0, -70.0, 56.0, -28.0, 8.0],
];

/// The largest order `k <= history.len() - 1` at which the last `k + 1` designs of
/// `history` and `next` are evenly spaced: each fits the one after it but for nearness,
/// is within [`NEAR_PREDICTED`] of it and differs from it, and every parameter the
/// iteration depends on is constant over them or in arithmetic or in geometric progression
/// (to 1e-9 relative: the rounding of a study plan's values).
fn evenly_spaced_order(history: &[WarmStart], next: &Params) -> usize {
    let Some(last) = history.last() else {
        return 0;
    };
    let n = history.len();
    // The designs' values, the oldest first, `next` last (a case's history is of one
    // control).
    let mut values = [[0.0; PARAMETERS.len()]; PREDICTION_ORDER + 2];
    for (v, s) in values.iter_mut().zip(history) {
        *v = s.values;
    }
    values[n] = crate::params::values(&design(next, last.control));
    let values = &values[..=n];
    // The pairs of consecutive designs from the newest back while each fits the one after
    // it (as `evaluate_from` takes a start, within `NEAR_PREDICTED`: a start of order 1
    // must be within `NEAR` too, which `fits` asks) and differs from it.
    let pair = |j: usize| {
        let a = &history[j];
        let fits = match history.get(j + 1) {
            Some(b) => a.fits_but_nearness(&b.params, b.control, b.model, Regime::of(&b.params)),
            None => {
                let base = match a.model {
                    ModelKind::Linear => next.linear(),
                    ModelKind::Nonlinear => *next,
                };
                a.fits_but_nearness(&base, a.control, a.model, Regime::of(&base))
            }
        };
        fits && near_values(&values[j], &values[j + 1], NEAR_PREDICTED)
            && values[j] != values[j + 1]
    };
    let mut order = (0..n)
        .rev()
        .take_while(|&j| pair(j))
        .count()
        .saturating_sub(1);
    // The parameters that vary over the designs (a sweep varies few), found row by row.
    let mut varies = [false; PARAMETERS.len()];
    for v in &values[1..] {
        for (slot, (a, b)) in varies.iter_mut().zip(v.iter().zip(&values[0])) {
            *slot |= a != b;
        }
    }
    for i in (0..PARAMETERS.len()).filter(|&i| varies[i]) {
        let x = |j: usize| values[j][i];
        if order == 0 {
            break;
        }
        // The windows of three designs from the newest back while they keep a progression
        // (a constant is an arithmetic one); `w` windows allow order `w`.
        let scale = values.iter().fold(0.0_f64, |m, v| m.max(v[i].abs()));
        let window = |j: usize| (x(j - 2), x(j - 1), x(j));
        let arithmetic = (2..=n)
            .rev()
            .take_while(|&j| {
                let (a, b, c) = window(j);
                arithmetic(a, b, c, scale)
            })
            .count();
        let geometric = (2..=n)
            .rev()
            .take_while(|&j| {
                let (a, b, c) = window(j);
                geometric(a, b, c)
            })
            .count();
        order = order.min(arithmetic.max(geometric));
    }
    order
}

/// Where an iteration starts, taken from a neighbouring design's fixed point (continuation
/// along a sweep): its equivalent coefficients and, for active control, its Riccati
/// solution, instead of the linear passive start.
#[derive(Debug, Clone)]
pub struct WarmStart {
    control: Control,
    model: ModelKind,
    /// The parameters of the design the start was taken from (its regime and comfort
    /// measure with them).
    params: Params,
    /// The values of the parameters the iteration depends on (`design(params, control)`),
    /// which the prediction compares along the sweep.
    values: [f64; PARAMETERS.len()],
    pub equivalent: Equivalent,
    pub riccati: Option<DMatrix<f64>>,
    /// Whether the start was extrapolated ([`WarmStart::predicted`]).
    predicted: bool,
    /// The order of the extrapolation along the row that made this start (0: a fixed
    /// point as it is); meaningless for a fixed point.
    order: usize,
    /// The fixed point's iteration's last secants, which seed the acceleration.
    secants: Secants,
}

impl WarmStart {
    /// The fixed point of a converged evaluation (`None` for one that did not converge).
    pub fn of(e: &Evaluation) -> Option<WarmStart> {
        e.report.converged().then(|| WarmStart {
            control: e.control,
            model: e.model,
            params: e.params,
            values: crate::params::values(&design(&e.params, e.control)),
            equivalent: e.equivalent,
            riccati: e.riccati.clone(),
            predicted: false,
            order: 0,
            secants: e.secants,
        })
    }

    /// What this fixed point differs by from `row`, the start [`WarmStart::predicted`]
    /// gave its design along its row of a grid (`None`: there was none, and the deviation
    /// is the fixed point itself): what [`WarmStart::corrected`] adds to the row starts of
    /// the rows after.
    pub fn deviation(&self, row: Option<&WarmStart>) -> Deviation {
        let minus = |x: f64, y: fn(&Equivalent) -> f64| x - row.map_or(0.0, |s| y(&s.equivalent));
        let riccati = match (&self.riccati, row.map(|s| s.riccati.as_ref())) {
            (Some(x), Some(Some(y))) if x.shape() == y.shape() => Some(x - y),
            (Some(x), None) => Some(x.clone()),
            _ => None,
        };
        Deviation {
            order: row.map(|s| s.order),
            values: self.values,
            equivalent: [
                minus(self.equivalent.c_eq, |e| e.c_eq),
                minus(self.equivalent.c_h, |e| e.c_h),
                minus(self.equivalent.k_h, |e| e.k_h),
            ],
            riccati,
        }
    }

    /// The start `row` ([`WarmStart::predicted`] along the row of a grid) of the design
    /// `next`, corrected by the deviations ([`WarmStart::deviation`]) of the designs up to
    /// [`CROSS_ORDER`] rows before it, `above` (the newest first): the deviations
    /// extrapolated across the rows by the polynomial through them. A row's prediction errs
    /// by nearly what the rows before erred by at the same point, so the sum errs far less
    /// (on the throughput study, by about a tenth; the polynomial is exact where the
    /// coefficients are the product of a function along the row and a polynomial of the
    /// row index of degree below the number of rows).
    ///
    /// A deviation is used only when it is of a row start of the same order as `row` and,
    /// with the designs before, in an even progression with `next` (every parameter
    /// constant, arithmetic or geometric, as [`WarmStart::predicted`] asks); a single one
    /// only when its design differs from `next` in one parameter. The correction is left
    /// out where it would change the sign of a coefficient: `None` where no correction
    /// applies (`row` is the start). A corrected start is *predicted* (its first pass is
    /// inexact, see [`iterate`]).
    pub fn corrected(row: &WarmStart, next: &Params, above: &[&Deviation]) -> Option<WarmStart> {
        let next_values = crate::params::values(&design(next, row.control));
        // The rows usable from the newest back: the same order, and evenly spaced.
        let usable = above
            .iter()
            .take(CROSS_ORDER + 1)
            .enumerate()
            .take_while(|&(j, d)| {
                let placed = match j {
                    0 => differ_in_one(&d.values, &next_values),
                    1 => progression(&d.values, &above[0].values, &next_values),
                    _ => progression(&d.values, &above[j - 1].values, &above[j - 2].values),
                };
                d.order == Some(row.order) && placed
            })
            .count();
        if usable == 0 {
            return None;
        }
        // Extrapolation to the next row: `EXTRAPOLATION` weights the oldest first.
        let weights = match usable {
            1 => &[1.0][..],
            k => &EXTRAPOLATION[k - 2][..k],
        };
        let terms = || above[..usable].iter().rev().zip(weights);
        let across = |i: usize| terms().map(|(d, w)| w * d.equivalent[i]).sum::<f64>();
        let e = Equivalent {
            c_eq: row.equivalent.c_eq + across(0),
            c_h: row.equivalent.c_h + across(1),
            k_h: row.equivalent.k_h + across(2),
        };
        if !same_signs(&e, &row.equivalent) {
            return None;
        }
        let mut riccati = row.riccati.clone();
        if let Some(x) = &mut riccati {
            let shaped =
                |d: &&Deviation| d.riccati.as_ref().is_some_and(|y| y.shape() == x.shape());
            if above[..usable].iter().all(shaped) {
                for (d, w) in terms() {
                    let y = d.riccati.as_ref().expect("every one is shaped, just above");
                    add_scaled(x, *w, y);
                }
            }
        }
        Some(WarmStart {
            control: row.control,
            model: row.model,
            params: row.params,
            values: row.values,
            equivalent: e,
            riccati,
            predicted: true,
            order: row.order,
            secants: row.secants,
        })
    }

    /// A start for the design `next` predicted from the fixed points `history` of the
    /// designs before it along a sweep (the oldest first): the coefficients and the
    /// Riccati solution extrapolated by the polynomial through the last `k + 1` of them, in
    /// their index. `k` is the largest order up to [`PREDICTION_ORDER`] at which those
    /// designs and `next` are evenly spaced (every parameter the iteration depends on
    /// constant, or in arithmetic or in geometric progression: a linear or a logarithmic
    /// axis), each design fits the one after it, the designs differ, and no coefficient
    /// changes sign; at `k = 0` it is the last fixed point as it is. `None` for an empty
    /// history.
    ///
    /// A start of order `k >= 1` is *predicted*: its first pass takes one Newton step on
    /// the Riccati equation from the predicted solution instead of solving it to rounding
    /// (see [`iterate`]).
    pub fn predicted(history: &[WarmStart], next: &Params) -> Option<WarmStart> {
        let last = history.last()?;
        let history = &history[history.len().saturating_sub(PREDICTION_ORDER + 1)..];
        let order = evenly_spaced_order(history, next);
        for k in (1..=order).rev() {
            let tail = &history[history.len() - 1 - k..];
            let weights = &EXTRAPOLATION[k - 1][..=k];
            // sum_j w_j y_j over the tail, the oldest first.
            let extrapolate = |f: fn(&Equivalent) -> f64| -> f64 {
                tail.iter()
                    .zip(weights)
                    .map(|(s, w)| w * f(&s.equivalent))
                    .sum()
            };
            let e = Equivalent {
                c_eq: extrapolate(|e| e.c_eq),
                c_h: extrapolate(|e| e.c_h),
                k_h: extrapolate(|e| e.k_h),
            };
            if !same_signs(&e, &last.equivalent) {
                continue;
            }
            // The newest term first, then the older ones in order.
            let riccati = match &last.riccati {
                Some(newest)
                    if tail.iter().all(|s| {
                        s.riccati
                            .as_ref()
                            .is_some_and(|y| y.shape() == newest.shape())
                    }) =>
                {
                    let mut sum = newest * weights[k];
                    for (s, w) in tail.iter().zip(weights).take(k) {
                        if let Some(y) = &s.riccati {
                            add_scaled(&mut sum, *w, y);
                        }
                    }
                    Some(sum)
                }
                _ => last.riccati.clone(),
            };
            return Some(WarmStart {
                control: last.control,
                model: last.model,
                params: last.params,
                values: last.values,
                equivalent: e,
                riccati,
                predicted: true,
                order: k,
                secants: last.secants,
            });
        }
        Some(WarmStart {
            order: 0,
            ..last.clone()
        })
    }

    /// Whether this start may start the point `p` (the parameters the iteration uses) of
    /// `control`, `model` and `regime`: the same control, model, regime and comfort
    /// measure, the designs within [`NEAR`] ([`NEAR_PREDICTED`] for a start predicted at
    /// order 3 or more), and both Bouc-Wen elements dissipative.
    fn fits(&self, p: &Params, control: Control, model: ModelKind, regime: Regime) -> bool {
        // The same control, so `values` are those of the design `near` compares.
        self.fits_but_nearness(p, control, model, regime)
            && near_values(
                &self.values,
                &crate::params::values(&design(p, control)),
                if self.predicted && self.order >= NEAR_PREDICTED_ORDER {
                    NEAR_PREDICTED
                } else {
                    NEAR
                },
            )
    }

    /// [`Self::fits`] but for the nearness of the designs.
    fn fits_but_nearness(
        &self,
        p: &Params,
        control: Control,
        model: ModelKind,
        regime: Regime,
    ) -> bool {
        self.control == control
            && self.model == model
            && Regime::of(&self.params) == regime
            && self.params.weights.comfort == p.weights.comfort
            && continues(p, regime)
            && continues(&self.params, regime)
    }
}

/// Whether a point of `regime` may start from a neighbour's fixed point: its hysteretic
/// state does not iterate, or its Bouc-Wen element is dissipative (`|eta| <= gamma`, the
/// classical condition). Where it is not, the iteration can have several fixed points: on
/// sweeps of speed and rho2 at eta = 10 to 20 000 gamma, several percent of the starts
/// from a neighbour only a few percent away ended at another fixed point (the control
/// effort up to twice the cold start's) or at the iteration limit.
fn continues(p: &Params, regime: Regime) -> bool {
    matches!(regime, Regime::Linear | Regime::Decoupled)
        || p.hysteresis.eta.abs() <= p.hysteresis.gamma
}

/// Whether every coefficient of `e` has the sign of `b`'s (or equals it): an
/// extrapolation that changes a sign is not used.
fn same_signs(e: &Equivalent, b: &Equivalent) -> bool {
    let same = |x: f64, y: f64| x == y || x * y > 0.0;
    same(e.c_eq, b.c_eq) && same(e.c_h, b.c_h) && same(e.k_h, b.k_h)
}

/// `x += w y` for matrices of the same shape, on their storage: a loop that vectorizes.
fn add_scaled(x: &mut DMatrix<f64>, w: f64, y: &DMatrix<f64>) {
    for (a, b) in x.as_mut_slice().iter_mut().zip(y.as_slice()) {
        *a += w * b;
    }
}

/// The largest degree of the polynomial across rows of [`WarmStart::corrected`] (it uses
/// the deviations of up to `CROSS_ORDER + 1` rows). On the 4000-point cut of the
/// throughput study (4 speeds, 25 values of rho3, rows of 40 values of rho2) in blocks of
/// 25 rows, degrees 0, 1, 2 and 3 took 2.329, 2.255, 2.230 and 2.230 passes a point
/// (2.476 along the rows alone, in blocks of one row).
pub const CROSS_ORDER: usize = 2;

/// A fixed point less the start its row predicted ([`WarmStart::deviation`]).
#[derive(Debug, Clone)]
pub struct Deviation {
    /// The order of that start (`None`: there was none).
    order: Option<usize>,
    /// The design's parameter values, as [`WarmStart`] keeps them.
    values: [f64; PARAMETERS.len()],
    /// `c_eq`, `c_h`, `k_h`.
    equivalent: [f64; 3],
    riccati: Option<DMatrix<f64>>,
}

/// Whether every parameter is constant or in arithmetic or geometric progression over the
/// designs `a`, `b`, `c` (to [`SPACING`]).
fn progression(
    a: &[f64; PARAMETERS.len()],
    b: &[f64; PARAMETERS.len()],
    c: &[f64; PARAMETERS.len()],
) -> bool {
    (0..PARAMETERS.len()).all(|i| {
        let (x, y, z) = (a[i], b[i], c[i]);
        // Most parameters are constant over a sweep: decided without the tests.
        (x == y && y == z)
            || arithmetic(x, y, z, x.abs().max(y.abs()).max(z.abs()))
            || geometric(x, y, z)
    })
}

/// The relative rounding of a study plan's values, to which designs count as evenly
/// spaced.
const SPACING: f64 = 1e-9;

/// Whether `x, y, z` are in arithmetic progression (a constant is one) to [`SPACING`]
/// times `scale`.
fn arithmetic(x: f64, y: f64, z: f64, scale: f64) -> bool {
    ((z - y) - (y - x)).abs() <= SPACING * scale
}

/// Whether `x, y, z` are in geometric progression to [`SPACING`] relative.
fn geometric(x: f64, y: f64, z: f64) -> bool {
    let same_sign = z * y > 0.0 && y * x > 0.0;
    let (a, b) = (z * x, y * y);
    same_sign && (a - b).abs() <= SPACING * a.abs().max(b.abs())
}

/// Whether two designs differ in at most one parameter.
fn differ_in_one(a: &[f64; PARAMETERS.len()], b: &[f64; PARAMETERS.len()]) -> bool {
    a.iter().zip(b).filter(|(x, y)| x != y).count() <= 1
}

/// Whether two designs' parameter values (of the parameters the iteration depends on: a
/// passive design's does not depend on the weights, [`design`]) differ by at most `limit`
/// (relative) in every one.
fn near_values(a: &[f64; PARAMETERS.len()], b: &[f64; PARAMETERS.len()], limit: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(&x, &y)| x == y || (x - y).abs() <= limit * x.abs().max(y.abs()))
}

/// The parameters the iteration of `control` depends on: `p`, with the default weights for
/// passive control.
fn design(p: &Params, control: Control) -> Params {
    let mut d = *p;
    if control == Control::Passive {
        d.weights = Params::default().weights;
    }
    d
}

/// [`evaluate`] from `start` (see [`WarmStart`]), to the same tolerance and with a deciding
/// exact pass, so that the result agrees with [`evaluate`]'s to that tolerance. A start
/// that does not fit (another control, model, regime or comfort measure, a design farther
/// than [`NEAR`] or, predicted at order 3 or more, than [`NEAR_PREDICTED`], a Bouc-Wen
/// element that is not dissipative) is ignored, and a point whose warm-started iteration
/// does not converge is evaluated again from the cold start: the result is then
/// [`evaluate`]'s.
///
/// # Errors
///
/// As [`evaluate`].
pub fn evaluate_from(
    params: &Params,
    control: Control,
    model: ModelKind,
    settings: &Settings,
    start: Option<&WarmStart>,
) -> Result<Evaluation, ModelError> {
    evaluate_from_in(params, control, model, settings, start, None)
}

/// [`evaluate_from`] with the storage of an earlier evaluation's system, `spare` (any
/// evaluation's [`Evaluation::system`]), for its passes to assemble theirs in: the same
/// result, without allocating a system (what a sweep does point after point).
///
/// # Errors
///
/// As [`evaluate`].
pub fn evaluate_from_in(
    params: &Params,
    control: Control,
    model: ModelKind,
    settings: &Settings,
    start: Option<&WarmStart>,
    spare: Option<System>,
) -> Result<Evaluation, ModelError> {
    let base = match model {
        ModelKind::Linear => params.linear(),
        ModelKind::Nonlinear => *params,
    };
    let regime = Regime::of(&base);
    let start = start.filter(|s| s.fits(&base, control, model, regime));
    let mut spare = spare;
    if start.is_some() {
        if let Ok((e, _)) = iterate(params, control, model, settings, None, start, spare.take()) {
            if e.report.converged() {
                return Ok(e);
            }
        }
    }
    // `evaluate`'s iteration.
    iterate(params, control, model, settings, None, None, spare).map(|(e, _)| e)
}

/// The constrained optimal controller of a design point ([`crate::constrained`]): the
/// equivalent-linear iteration with, at each pass, the multipliers of `limits` for the
/// pass's coefficients; the controller is the LQR design with `rho2`, `rho3` the
/// multipliers and `rho4 + rho_u`, and the objective `rho1 E[y1''^2] + rho4 E[u^2]` with
/// the parameters' own `rho1` and `rho4` (their `rho2` and `rho3` only start the search).
#[derive(Debug, Clone)]
pub struct ConstrainedEvaluation {
    /// The design at the fixed point; its parameters carry the multipliers as weights.
    pub evaluation: Evaluation,
    pub limits: Limits,
    /// How each pass found its constrained optimum.
    pub method: Method,
    pub multipliers: Multipliers,
    /// `rho1 E[y1''^2] + rho4 E[u^2]`.
    pub objective: f64,
}

/// Evaluates the constrained optimal controller of a design point under `limits`, each
/// pass's optimum found by `method`. With [`Method::Sdp`] each pass's design is the LQR
/// design at the KKT multipliers polished from the SDP's, accepted only when the SDP's own
/// design agrees with it to the SDP's accuracy (`sdp.rs`: polish and check), whether
/// Clarabel ended `Solved` or `AlmostSolved` (its reduced tolerances); its solver report
/// includes the SDP's residual.
///
/// # Errors
///
/// As [`evaluate`]; no limit (`InvalidLimit`); limits that no stabilizing controller meets
/// (`Infeasible`); multipliers not found (`DualNotConverged`); an SDP that ends without a
/// solution, or whose solution is not within its accuracy of the KKT point near it
/// (`SdpFailed`).
pub fn evaluate_constrained(
    params: &Params,
    model: ModelKind,
    limits: &Limits,
    method: Method,
    settings: &Settings,
) -> Result<ConstrainedEvaluation, ModelError> {
    if params.weights.comfort != Comfort::Raw {
        return Err(ModelError::InvalidLimit {
            name: "weights.comfort".to_string(),
            value: f64::NAN,
            expected: "comfort = raw for a constrained design (it minimizes rho1 E[y1''^2] + \
                       rho4 E[u^2]; frequency-shaped comfort is a weight of the LQR design)",
        });
    }
    if limits.is_empty() {
        return Err(ModelError::InvalidLimit {
            name: "limits".to_string(),
            value: 0.0,
            expected: "at least one limit (rms_stroke, rms_tyre_deflection, rms_control_force)",
        });
    }
    let (evaluation, multipliers) = iterate(
        params,
        Control::Active,
        model,
        settings,
        Some((limits, method)),
        None,
        None,
    )?;
    let multipliers = multipliers.expect("an active design with limits has multipliers");
    let m = &evaluation.metrics;
    // The result must be the KKT point it claims to be (a check on the search, not part of
    // it): every limit met, and every limit with a positive multiplier met with equality.
    if evaluation.report.converged() {
        let achieved = [m.j2, m.j3, m.j4];
        let weight = [multipliers.rho2, multipliers.rho3, multipliers.rho_u];
        for (i, limit) in limits.values().iter().enumerate() {
            let Some(limit) = limit else { continue };
            let ratio = achieved[i] / (limit * limit);
            let off = if weight[i] > 0.0 {
                (ratio - 1.0).abs()
            } else {
                (ratio - 1.0).max(0.0)
            };
            if off.is_nan() || off > KKT_CHECK {
                return Err(ModelError::DualNotConverged {
                    iteration: evaluation.report.iterations,
                    residual: off,
                });
            }
        }
    }
    let objective = params.weights.rho1 * m.j1 + params.weights.rho4 * m.j4;
    Ok(ConstrainedEvaluation {
        evaluation,
        limits: *limits,
        method,
        multipliers,
        objective,
    })
}

/// The relative error in a limited variance at which a converged constrained design is
/// refused: met with equality where its multiplier is positive, met elsewhere. The search
/// stops at 1e-11; the equivalent-linearization iteration moves the final pass's
/// variances by about its tolerance.
const KKT_CHECK: f64 = 1e-6;

/// The LQR design of one pass at the weights of `q` (an oracle of the multipliers'
/// searches), with exact solves on the default kernel.
fn lqr_pass(
    q: &Params,
    eq: &Equivalent,
    regime: Regime,
    noise: &DMatrix<f64>,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<Pass, ModelError> {
    let settings = CareSettings::default();
    let workspace = &mut Workspace::new();
    if regime == Regime::Algebraic {
        solve_pass_algebraic(
            q,
            eq,
            Control::Active,
            &settings,
            riccati,
            iteration,
            workspace,
            None,
        )
    } else {
        solve_pass(
            q,
            eq,
            Control::Active,
            noise,
            &settings,
            riccati,
            iteration,
            workspace,
            None,
        )
    }
}

/// The metrics of the LQR design of one pass at the weights of `q` (for the multipliers'
/// search), with exact solves.
fn design_metrics(
    q: &Params,
    eq: &Equivalent,
    regime: Regime,
    noise: &DMatrix<f64>,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<Metrics, ModelError> {
    let pass = lqr_pass(q, eq, regime, noise, riccati, iteration)?;
    let sys = pass.sys.unwrap_or_else(|| System::new(q, eq));
    let mut k = [0.0; STATES];
    if let Some(gain) = &pass.gain {
        k.copy_from_slice(gain.as_slice());
    }
    if matches!(regime, Regime::Linear | Regime::Decoupled) {
        k[state::Z] = 0.0;
    }
    Ok(metrics(&sys, q, &k, &pass.cov))
}

/// The weights of `base` with the multipliers of a constrained design.
fn with_multipliers(base: &Params, m: Multipliers) -> Params {
    let mut q = *base;
    q.weights.rho2 = m.rho2;
    q.weights.rho3 = m.rho3;
    q.weights.rho4 = base.weights.rho4 + m.rho_u;
    q
}

/// The multipliers of `limits` for the pass at `eq` (`start`: the previous pass's, or none
/// for the first, which starts from the parameters' own rho2 and rho3).
#[allow(clippy::too_many_arguments)]
fn multipliers_of(
    base: &Params,
    eq: &Equivalent,
    regime: Regime,
    noise: &DMatrix<f64>,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
    limits: &Limits,
    start: Option<Multipliers>,
) -> Result<Multipliers, ModelError> {
    let start = start.unwrap_or(Multipliers {
        rho2: base.weights.rho2,
        rho3: base.weights.rho3,
        rho_u: 0.0,
    });
    // The natural size of each multiplier: the objective over its limit squared.
    let probe = design_metrics(
        &with_multipliers(base, start),
        eq,
        regime,
        noise,
        riccati,
        iteration,
    )?;
    let scale = objective_scale(
        limits,
        base.weights.rho1 * probe.j1 + base.weights.rho4 * probe.j4,
    );
    let mut oracle = |m: Multipliers| -> Result<[f64; 3], ModelError> {
        let q = with_multipliers(base, m);
        let mm = design_metrics(&q, eq, regime, noise, riccati, iteration)?;
        Ok([mm.j2, mm.j3, mm.j4])
    };
    match constrained::solve(limits, scale, start, &mut oracle) {
        Ok((m, _)) => Ok(m),
        Err(DualFailure::Model(e)) => Err(e),
        Err(DualFailure::Infeasible(which)) => Err(infeasible(limits, &which, iteration)),
        Err(DualFailure::NotConverged { residual }) => Err(ModelError::DualNotConverged {
            iteration,
            residual,
        }),
    }
}

/// The natural size of each multiplier: the objective over its limit squared (1 for a
/// limit not set).
fn objective_scale(limits: &Limits, objective: f64) -> [f64; 3] {
    let objective = objective.max(f64::MIN_POSITIVE);
    let lim = limits.values();
    std::array::from_fn(|i| lim[i].map_or(1.0, |v| objective / (v * v)))
}

/// `Infeasible`, naming the limits `which` (indices of [`constrained::LIMITED`]).
fn infeasible(limits: &Limits, which: &[usize], iteration: usize) -> ModelError {
    let lim = limits.values();
    ModelError::Infeasible {
        limits: which
            .iter()
            .map(|&i| format!("{} <= {}", constrained::LIMITED[i], lim[i].unwrap_or(0.0)))
            .collect::<Vec<_>>()
            .join(" and "),
        iteration,
    }
}

/// The number of states of [`reduction`].
const REDUCED_STATES: usize = 5;

/// The states [`reduction`] keeps, in order.
const KEPT: [usize; REDUCED_STATES] = {
    use state::{H, Y1, Y1_RATE, Y2, Y2_RATE};
    [Y1, Y1_RATE, Y2, Y2_RATE, H]
};

/// The states a design can act on, as `x = T x_r`, `x_r = L x` with the subspace
/// `x = T x_r` invariant under F and G and holding the noise: the five states without z,
/// with z = 0 when it is decoupled (alpha = 1) and z = -c_h q at gamma = 0; `None` for
/// the hysteretic regime, which needs all six.
fn reduction(regime: Regime, eq: &Equivalent) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let t = reduction_basis(regime, eq)?;
    let mut l = DMatrix::<f64>::zeros(REDUCED_STATES, STATES);
    for (i, &k) in KEPT.iter().enumerate() {
        l[(i, k)] = 1.0;
    }
    Some((DMatrix::from_fn(STATES, REDUCED_STATES, |r, c| t[r][c]), l))
}

/// `T` of [`reduction`], row by row (`L` selects the states [`KEPT`]).
fn reduction_basis(regime: Regime, eq: &Equivalent) -> Option<[[f64; REDUCED_STATES]; STATES]> {
    if regime == Regime::Hysteretic {
        return None;
    }
    let mut t = [[0.0; REDUCED_STATES]; STATES];
    for (i, &k) in KEPT.iter().enumerate() {
        t[k][i] = 1.0;
    }
    if regime == Regime::Algebraic {
        t[state::Z][0] = -eq.c_h;
        t[state::Z][2] = eq.c_h;
    }
    Some(t)
}

/// One pass of the `sdp` method: the constrained optimum of the system at `eq` by the SDP
/// of [`crate::sdp`], posed on the states of [`reduction`] and scaled by a reference: the
/// LQR design at the multipliers `start` (the previous pass's, or none for the first, which
/// starts from the parameters' own rho2 and rho3). The SDP's multipliers are then polished
/// to the KKT point near them ([`multipliers_of`] from the SDP's multipliers: the LQR design
/// at the multipliers is the exact optimum for them), and the pass's design is the LQR
/// design at the polished multipliers, accepted only if the SDP's own design (its gain, its
/// covariance by a Lyapunov solve of its closed loop, its multipliers) lies within the
/// SDP's accuracy of it ([`crate::sdp::Check`]): the SDP decides the design, the polish
/// removes the interior-point method's noise below its tolerance. A reference far from
/// the SDP's solution (a multiplier off by more than [`REFERENCE_FAR`]) leaves the SDP's
/// coordinates unbalanced at its solution and its accuracy poor: the SDP is then solved
/// again in the coordinates of the polished design, and that solution is checked.
#[allow(clippy::too_many_arguments)]
fn sdp_pass(
    base: &Params,
    eq: &Equivalent,
    regime: Regime,
    noise: &DMatrix<f64>,
    riccati: Option<&DMatrix<f64>>,
    limits: &Limits,
    start: Option<Multipliers>,
    iteration: usize,
) -> Result<(Pass, Multipliers), ModelError> {
    let start = start.unwrap_or(Multipliers {
        rho2: base.weights.rho2,
        rho3: base.weights.rho3,
        rho_u: 0.0,
    });
    let lqr = |m: Multipliers, riccati: Option<&DMatrix<f64>>| {
        lqr_pass(
            &with_multipliers(base, m),
            eq,
            regime,
            noise,
            riccati,
            iteration,
        )
    };
    let sys = System::new(base, eq);
    let gain_of = |pass: &Pass| {
        let mut k = [0.0; STATES];
        if let Some(gain) = &pass.gain {
            k.copy_from_slice(gain.as_slice());
        }
        if matches!(regime, Regime::Linear | Regime::Decoupled) {
            k[state::Z] = 0.0;
        }
        k
    };
    let (t, l) = reduction(regime, eq).unwrap_or_else(|| {
        (
            DMatrix::identity(STATES, STATES),
            DMatrix::identity(STATES, STATES),
        )
    });
    let f = &l * &sys.f * &t;
    let g = &l * &sys.g;
    let w = &l * noise * l.transpose();
    let acc = t.transpose() * &sys.f_row;
    let e_q = t.transpose() * &sys.e_q;
    let e_t = t.transpose() * &sys.e_t;
    // The SDP scaled by the LQR design `reference`.
    let sdp = |reference: &Pass| -> Result<crate::sdp::Solution, ModelError> {
        let ref_metrics = metrics(&sys, base, &gain_of(reference), &reference.cov);
        let cov = &l * &reference.cov * l.transpose();
        let cov = (&cov + cov.transpose()) * 0.5;
        let s = reference
            .riccati
            .as_ref()
            .expect("an active pass has a Riccati solution");
        let s = t.transpose() * s * &t;
        let s = (&s + s.transpose()) * 0.5;
        let problem = crate::sdp::Problem {
            f: &f,
            g: &g,
            w: &w,
            acc: &acc,
            acc_u: 1.0 / base.vehicle.sprung_mass,
            e_q: &e_q,
            e_t: &e_t,
            rho1: base.weights.rho1,
            rho4: base.weights.rho4,
            limits: limits.values(),
            reference: &cov,
            reference_riccati: &s,
            reference_j1: ref_metrics.j1,
            reference_j4: ref_metrics.j4,
        };
        crate::sdp::solve(&problem).map_err(|failure| match failure {
            crate::sdp::Failure::Infeasible(which) => infeasible(limits, &which, iteration),
            crate::sdp::Failure::Reference => ModelError::SdpFailed {
                iteration,
                reason: "the reference design's covariance is not positive definite".to_string(),
            },
            crate::sdp::Failure::Solver(status) => ModelError::SdpFailed {
                iteration,
                reason: format!("Clarabel ended with status {status:?}"),
            },
        })
    };
    let reference = lqr(start, riccati)?;
    let mut solution = sdp(&reference)?;
    let ref_riccati = reference.riccati.as_ref();
    let raw = Multipliers::from_array(solution.multipliers);
    let m = multipliers_of(
        base,
        eq,
        regime,
        noise,
        ref_riccati,
        iteration,
        limits,
        Some(raw),
    )
    .map_err(|e| match e {
        ModelError::DualNotConverged { .. } | ModelError::Infeasible { .. } => {
            ModelError::SdpFailed {
                iteration,
                reason: format!("its multipliers do not refine to a KKT point ({e})"),
            }
        }
        e => e,
    })?;
    let polished = lqr(m, ref_riccati)?;
    let k = gain_of(&polished);
    let best = metrics(&sys, base, &k, &polished.cov);
    let objective = base.weights.rho1 * best.j1 + base.weights.rho4 * best.j4;
    let scale = objective_scale(limits, objective);
    let far = (0..3).any(|i| {
        let floor = REFERENCE_FLOOR * scale[i];
        let (a, b) = (start.as_array()[i].max(floor), raw.as_array()[i].max(floor));
        a.max(b) > REFERENCE_FAR * a.min(b)
    });
    if far {
        // Should the second solve fail, the first one's solution is checked.
        if let Ok(again) = sdp(&polished) {
            solution = again;
        }
    }
    // The SDP's own design: its covariance by a Lyapunov solve of its closed loop.
    let closed = &f - &g * &solution.gain;
    let lyap = covariance(&closed, &w, &mut Workspace::new()).map_err(|source| {
        solver_error(
            "Lyapunov equation of the SDP design's closed loop",
            iteration,
            base,
            eq,
            source,
        )
    })?;
    let cov_sdp = &t * &lyap.p * t.transpose();
    let cov_sdp = (&cov_sdp + cov_sdp.transpose()) * 0.5;
    let mut k_sdp = [0.0; STATES];
    k_sdp.copy_from_slice((&solution.gain * &l).as_slice());
    let own = metrics(&sys, base, &k_sdp, &cov_sdp);
    let design = |m: &Metrics, gain, multipliers: [f64; 3]| crate::sdp::Design {
        objective: base.weights.rho1 * m.j1 + base.weights.rho4 * m.j4,
        variances: [m.j2, m.j3, m.j4],
        gain,
        multipliers,
    };
    let check = crate::sdp::Check::of(
        &design(&own, &k_sdp, solution.multipliers),
        &design(&best, &k, m.as_array()),
        &polished.cov,
        limits.values(),
        scale,
    );
    check
        .accept()
        .map_err(|reason| ModelError::SdpFailed { iteration, reason })?;
    // The SDP's solution passed the check (whichever of Solved and AlmostSolved Clarabel
    // said): its residual is reported, the design is the polished one.
    let sdp_report = SolverReport {
        status: ridelab_solver::Status::Converged,
        residual: solution.residual,
    };
    let pass = Pass {
        sys: Some(System::new(&with_multipliers(base, m), eq)),
        solver: polished.solver.worst(sdp_report),
        gain: polished.gain,
        riccati: polished.riccati,
        cov: polished.cov,
    };
    Ok((pass, m))
}

/// A pass's reference design is far from the SDP's solution when a multiplier differs by
/// more than this factor (each taken at least [`REFERENCE_FLOOR`] of its scale: a weight far
/// below its scale barely moves the design).
const REFERENCE_FAR: f64 = 2.0;
const REFERENCE_FLOOR: f64 = 1e-2;

/// The iteration of [`evaluate`], and with `design` that of [`evaluate_constrained`]; from
/// `from` (a start that fits, see [`evaluate_from`]) instead of the linear passive start;
/// its first pass assembles its system in `spare` where there is one.
fn iterate(
    params: &Params,
    control: Control,
    model: ModelKind,
    settings: &Settings,
    design: Option<(&Limits, Method)>,
    from: Option<&WarmStart>,
    spare: Option<System>,
) -> Result<(Evaluation, Option<Multipliers>), ModelError> {
    params.validate(control)?;
    settings.validate()?;
    crate::scale::check_scales(params, control, model)?;
    let base = match model {
        ModelKind::Linear => params.linear(),
        ModelKind::Nonlinear => *params,
    };
    let mut p = base;
    let mut multipliers: Option<Multipliers> = None;
    let regime = Regime::of(&p);
    // D Q_w D', the same for the start and every pass.
    let noise = System::noise_of(&p);
    let mut eq = match from {
        Some(n) => n.equivalent,
        None => start(&p, regime, &noise)?,
    };

    // The direct kernel solves the Newton steps' Lyapunov equations and the closed loop's
    // covariance where it certifies the loop stable (the Schur path where it does not).
    let care_settings = CareSettings {
        kernel: Kernel::Direct,
        ..CareSettings::default()
    };
    let mut history = Vec::new();
    // The solver's factors from pass to pass: the equations of successive passes are near
    // (the same partition, coefficients that settle), and each pass's solves refine on the
    // factors of an earlier one while they are near enough.
    let mut workspace = Workspace::new();
    // The storage of the last pass's system (at the first, the caller's), which the next
    // pass assembles its own in.
    let mut spare = spare;
    let mut riccati: Option<DMatrix<f64>> = from.and_then(|n| n.riccati.clone());
    let mut iteration = 0;
    let mut relaxation = settings.relaxation;
    let mut accelerator = Anderson::new(&eq);
    if let Some(s) = from {
        accelerator.seed(&s.secants);
    }
    let mut secants = Secants::default();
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
        ..care_settings.clone()
    };
    // Set by an inexact pass whose change met the tolerance: the next pass, at the same
    // coefficients, is exact and decides. (Keyed on the change alone, a tolerance above
    // INEXACT_ABOVE made every confirming pass inexact again, and the loop never ended.)
    let mut confirm = false;
    loop {
        iteration += 1;
        if regime == Regime::Algebraic {
            eq.k_h = 0.0;
        }
        // A predicted start's first pass is inexact too: its Riccati solution is
        // extrapolated along the sweep, and one Newton step from it is as accurate as the
        // predicted coefficients.
        let predicted = iteration == 1 && from.is_some_and(|s| s.predicted);
        let inexact = !confirm
            && riccati.is_some()
            && (predicted || history.last().is_some_and(|&c| c > INEXACT_ABOVE));
        confirm = false;
        let care_settings = if inexact {
            &inexact_settings
        } else {
            &care_settings
        };
        let mut sdp_solved = None;
        if let Some((limits, Method::Sdp)) = design {
            let (pass, m) = sdp_pass(
                &base,
                &eq,
                regime,
                &noise,
                riccati.as_ref(),
                limits,
                multipliers,
                iteration,
            )?;
            multipliers = Some(m);
            p = with_multipliers(&base, m);
            sdp_solved = Some(pass);
        } else if let Some((limits, Method::Dual)) = design {
            let m = multipliers_of(
                &base,
                &eq,
                regime,
                &noise,
                riccati.as_ref(),
                iteration,
                limits,
                multipliers,
            )?;
            multipliers = Some(m);
            p = with_multipliers(&base, m);
        }
        let solved = if let Some(pass) = sdp_solved {
            Ok(pass)
        } else if control == Control::Active && p.weights.comfort == Comfort::Iso2631 {
            solve_pass_shaped(&p, &eq, regime, care_settings, riccati.as_ref(), iteration)
        } else if regime == Regime::Algebraic {
            solve_pass_algebraic(
                &p,
                &eq,
                control,
                care_settings,
                riccati.as_ref(),
                iteration,
                &mut workspace,
                spare.take(),
            )
        } else {
            solve_pass(
                &p,
                &eq,
                control,
                &noise,
                care_settings,
                riccati.as_ref(),
                iteration,
                &mut workspace,
                spare.take(),
            )
        };
        let Pass {
            sys,
            gain,
            riccati: s,
            cov,
            solver,
        } = match (solved, fallback.take()) {
            (Ok(pass), _) => pass,
            (Err(_), Some(plain)) if iteration < settings.max_iterations => {
                accelerator.reset();
                eq = plain;
                continue;
            }
            (Err(e), _) => return Err(out_of_scale_or(e, &p, &eq, control)),
        };
        let done = if regime == Regime::Linear {
            Some(Status::Converged)
        } else {
            let next = regime.coefficients(&p, &moments(&cov), stroke_variance(&cov));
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
                secants = accelerator.secants(&eq, &next);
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
        let Some(status) = done else {
            spare = sys;
            continue;
        };
        let report = IterationReport {
            status: decided(status, solver),
            iterations: iteration,
            history,
            unsettled,
            solver,
        };
        let pass = Pass {
            sys,
            gain,
            riccati,
            cov,
            solver,
        };
        return finish(&p, control, model, regime, eq, pass, report).map(|mut e| {
            e.secants = secants;
            (e, multipliers)
        });
    }
}

/// The status of an evaluation whose iteration ended with `status` at a pass whose solves
/// report `solver`: a converged iteration is flagged `Inaccurate` when a solve was not
/// accurate to its tolerance; anything else stands.
fn decided(status: Status, solver: SolverReport) -> Status {
    if status == Status::Converged && solver.status != ridelab_solver::Status::Converged {
        Status::Inaccurate
    } else {
        status
    }
}

/// The evaluation at the pass that decided: the system (assembled once, here, for a
/// passive pass), the gain, the outputs and their checks.
fn finish(
    p: &Params,
    control: Control,
    model: ModelKind,
    regime: Regime,
    eq: Equivalent,
    pass: Pass,
    report: IterationReport,
) -> Result<Evaluation, ModelError> {
    let sys = pass.sys.unwrap_or_else(|| System::new(p, &eq));
    let mut k = [0.0; STATES];
    let mut filter_gain = None;
    if let Some(gain) = &pass.gain {
        k.copy_from_slice(&gain.as_slice()[..STATES]);
        if gain.len() == STATES + FILTER_STATES {
            let mut f = [0.0; FILTER_STATES];
            f.copy_from_slice(&gain.as_slice()[STATES..]);
            filter_gain = Some(f);
        }
    }
    if matches!(regime, Regime::Linear | Regime::Decoupled) {
        // z is decoupled from the dynamics and the cost: its gain is zero by structure,
        // not by rounding.
        k[state::Z] = 0.0;
    }
    let mut e = Evaluation {
        control,
        model,
        params: *p,
        equivalent: eq,
        system: sys,
        gain: k,
        filter_gain,
        riccati: pass.riccati,
        covariance: pass.cov,
        metrics: Metrics {
            j1: 0.0,
            j2: 0.0,
            j3: 0.0,
            j4: 0.0,
            j: 0.0,
        },
        iso: Iso {
            weighted_acceleration_variance: 0.0,
            dynamic_load_ratio: 0.0,
            lift_off_probability: 0.0,
        },
        report,
        secants: Secants::default(),
    };
    let weighted = if e.filter_gain.is_some() {
        // The design's own loop holds a_w: its variance is a quadratic form of the
        // covariance, and it is what rho1 weights.
        let l = e.weighted_loop();
        e.metrics = loop_metrics(&l, &e.covariance, p);
        Some(quadratic(&l.weighted_acceleration, &e.covariance))
    } else {
        e.metrics = metrics(&e.system, p, &k, &e.covariance);
        None
    };
    check_outputs(
        p,
        &e.metrics,
        &e.full_gain(),
        &e.covariance,
        e.riccati.as_ref(),
        e.report.iterations,
    )?;
    e.iso = iso_outputs(p, regime, &eq, &e, weighted)?;
    Ok(e)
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

/// The error of a pass that failed: when its coefficients (or, for active control, its
/// weights) are out of the scales the solvers resolve, that is the reason
/// ([`crate::scale::check_equivalent`]); otherwise the solver's error stands.
fn out_of_scale_or(e: ModelError, p: &Params, eq: &Equivalent, control: Control) -> ModelError {
    if !matches!(e, ModelError::Solver { .. } | ModelError::Unstable { .. }) {
        return e;
    }
    match crate::scale::check_equivalent(p, eq, control) {
        Err(mut reason) => {
            if let ModelError::OutOfScale { failed, .. } = &mut reason {
                *failed = Some(Box::new(e));
            }
            reason
        }
        Ok(()) => e,
    }
}

/// The postcondition of an `Ok`: every output finite. The solvers return finite matrices,
/// so what can overflow is the performance index (large weights times the measures), named
/// by its largest term; anything else is reported as the divergence it is.
fn check_outputs(
    p: &Params,
    m: &Metrics,
    gain: &[f64],
    cov: &DMatrix<f64>,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<(), ModelError> {
    // The common case in one sum: NaN and infinity propagate into it (a sum of large finite
    // numbers that overflows only sends it to the checks below, which then pass).
    let sum = |values: &[f64]| values.iter().fold(0.0, |a, &v| a + v);
    let total = sum(&[m.j1, m.j2, m.j3, m.j4, m.j]) + sum(gain) + sum(cov.as_slice());
    let total = total + riccati.map_or(0.0, |s| sum(s.as_slice()));
    if total.is_finite() {
        return Ok(());
    }
    let w = &p.weights;
    if [m.j1, m.j2, m.j3, m.j4].iter().all(|v| v.is_finite()) && !m.j.is_finite() {
        let terms = [
            ("weights.rho1", w.rho1, w.rho1 * m.j1),
            ("weights.rho2", w.rho2, w.rho2 * m.j2),
            ("weights.rho3", w.rho3, w.rho3 * m.j3),
            ("weights.rho4", w.rho4, w.rho4 * m.j4),
        ];
        let (key, value, _) = terms
            .into_iter()
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .expect("four terms");
        return Err(ModelError::OutOfScale {
            key,
            value,
            quantity: "the performance index J = rho1 J1 + rho2 J2 + rho3 J3 + rho4 J4",
            ratio: m.j,
            lo: 0.0,
            hi: f64::MAX,
            why: "a weight times its measure overflows the floating-point range",
            failed: None,
            set_by: format!(
                "weights.rho1 = {}, weights.rho2 = {}, weights.rho3 = {}, weights.rho4 = {}; \
                 J1 = {:e}, J2 = {:e}, J3 = {:e}, J4 = {:e}",
                crate::error::number(w.rho1),
                crate::error::number(w.rho2),
                crate::error::number(w.rho3),
                crate::error::number(w.rho4),
                m.j1,
                m.j2,
                m.j3,
                m.j4
            ),
        });
    }
    let diverged = |what: &'static str, values: &[f64]| match values.iter().find(|v| !v.is_finite())
    {
        Some(&value) => Err(ModelError::Diverged {
            iteration,
            what,
            value,
        }),
        None => Ok(()),
    };
    diverged("the performance measures", &[m.j1, m.j2, m.j3, m.j4, m.j])?;
    diverged("the gain", gain)?;
    diverged("the covariance", cov.as_slice())?;
    diverged(
        "the Riccati solution",
        riccati.map_or(&[], |s| s.as_slice()),
    )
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
                crate::error::number(h.eta),
                crate::error::number(h.gamma)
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
            crate::error::number(h.eta),
            crate::error::number(h.gamma),
            crate::error::number(h.amplitude)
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
/// step from the previous pass's solution, whose error is then of the order of the
/// square of the change). On the throughput study's first 1000 points (with a cubic
/// prediction, `PREDICTION_ORDER` = 3 then), 1e-6 took 3.20
/// passes per point and 3% fewer instructions than 1e-7 (3.49 passes, the last of them
/// often only confirming a fixed point found inexactly); 1e-5 took as many passes as 1e-6
/// but more Newton steps (+4%).
const INEXACT_ABOVE: f64 = 1e-6;

/// What one pass computes.
struct Pass {
    /// The system of the pass; a passive pass builds only F, and the system is assembled
    /// once, for the result.
    sys: Option<System>,
    /// The gain of an active pass.
    gain: Option<DMatrix<f64>>,
    riccati: Option<DMatrix<f64>>,
    cov: DMatrix<f64>,
    /// The pass's Riccati and Lyapunov solves.
    solver: SolverReport,
}

impl SolverReport {
    fn of_lyap(l: &ridelab_solver::Lyap) -> Self {
        Self {
            status: l.report.status,
            residual: l.report.residual,
        }
    }

    fn of_care(c: &ridelab_solver::Care) -> Self {
        Self {
            status: c.report.status,
            residual: c.report.residual,
        }
    }
}

/// The stationary covariance of a passive pass: the direct (Kronecker) kernel, which skips
/// the Schur form (on the factors of `workspace` where they are near); the solver's Schur
/// path decides whenever it cannot certify its answer.
fn covariance(
    f: &DMatrix<f64>,
    w: &DMatrix<f64>,
    workspace: &mut Workspace,
) -> Result<ridelab_solver::Lyap, SolverError> {
    let settings = LyapSettings {
        kernel: Kernel::Direct,
        ..LyapSettings::default()
    };
    lyap_in(f, w, &settings, workspace)
}

/// One pass: the equivalent-linear system for `eq`, its gain (active: the Riccati solution,
/// warm-started from `riccati`) and the stationary covariance, on the solver's `workspace`
/// of the passes before; the system is assembled in the storage of the last pass's
/// (`spare`) where there is one.
#[allow(clippy::too_many_arguments)]
fn solve_pass(
    p: &Params,
    eq: &Equivalent,
    control: Control,
    noise: &DMatrix<f64>,
    care_settings: &CareSettings,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
    workspace: &mut Workspace,
    spare: Option<System>,
) -> Result<Pass, ModelError> {
    match control {
        Control::Passive => {
            let lyap = covariance(&System::dynamics(p, eq), noise, workspace)
                .map_err(|source| solver_error("Lyapunov equation", iteration, p, eq, source))?;
            Ok(Pass {
                sys: None,
                gain: None,
                riccati: None,
                solver: SolverReport::of_lyap(&lyap),
                cov: lyap.p,
            })
        }
        Control::Active => {
            let sys = System::reassembled(spare, p, eq);
            // The Riccati solution and the covariance of its closed loop, on one Schur form
            // of the closed loop.
            let (sol, cov) = care_lyap_from(
                &sys.f,
                &sys.g,
                &sys.a,
                &sys.b,
                Some(&sys.n),
                noise,
                riccati,
                care_settings,
                workspace,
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
                solver: SolverReport::of_care(&sol).worst(SolverReport::of_lyap(&cov)),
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
#[allow(clippy::too_many_arguments)]
fn solve_pass_algebraic(
    p: &Params,
    eq: &Equivalent,
    control: Control,
    care_settings: &CareSettings,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
    workspace: &mut Workspace,
    spare: Option<System>,
) -> Result<Pass, ModelError> {
    let sys = System::reassembled(spare, p, eq);
    let (t, l) = reduction(Regime::Algebraic, eq).expect("gamma = 0 has five states");
    let f5 = &l * &sys.f * &t;
    let g5 = &l * &sys.g;
    let w5 = &l * sys.noise() * l.transpose();
    let (gain, s, cov5, solver) = match control {
        Control::Passive => {
            let lyap = covariance(&f5, &w5, workspace).map_err(|source| ModelError::Solver {
                stage: "Lyapunov equation (gamma = 0: z = -c_h q eliminated)",
                iteration,
                source,
            })?;
            let solver = SolverReport::of_lyap(&lyap);
            (None, None, lyap.p, solver)
        }
        Control::Active => {
            let a5 = t.transpose() * &sys.a * &t;
            let n5 = t.transpose() * &sys.n;
            // Weights that overflowed in the full system (inf) turn into NaN in the
            // projection (inf times the zeros of T): say so, rather than hand the solver a
            // NaN to report.
            if !(a5.iter().chain(n5.iter()).all(|v| v.is_finite())) {
                return Err(ModelError::Solver {
                    stage: "Riccati equation (gamma = 0: z = -c_h q eliminated)",
                    iteration,
                    source: SolverError::Overflow {
                        what: "the performance index's weights A and N",
                    },
                });
            }
            let start = riccati.map(|s| t.transpose() * s * &t);
            let (sol, cov) = care_lyap_from(
                &f5,
                &g5,
                &a5,
                &sys.b,
                Some(&n5),
                &w5,
                start.as_ref(),
                care_settings,
                workspace,
            )
            .map_err(|source| ModelError::Solver {
                stage: "Riccati equation and closed-loop covariance (gamma = 0: z = -c_h q \
                        eliminated)",
                iteration,
                source,
            })?;
            let s6 = l.transpose() * &sol.x * &l;
            let solver = SolverReport::of_care(&sol).worst(SolverReport::of_lyap(&cov));
            (Some(&sol.k * &l), Some(s6), cov.p, solver)
        }
    };
    let mut cov = &t * cov5 * t.transpose();
    cov = (&cov + cov.transpose()) * 0.5;
    Ok(Pass {
        sys: Some(sys),
        gain,
        riccati: s,
        cov,
        solver,
    })
}

/// One pass of frequency-shaped optimal control (`weights.comfort = iso2631`,
/// docs/model.md section 7): the plant, on the states of [`reduction`] where z is
/// decoupled or algebraic, augmented with Wk driven by the acceleration `f x + u / M`; the
/// index `rho1 a_w^2 + rho2 q^2 + rho3 (y2 - h)^2 + rho4 u^2` (no cross term: `a_w` does
/// not see `u`); the Riccati solution and the covariance of the closed loop on the
/// augmented state. Returned over `[x, x_f]` (`x = T x_r`, `x_r = L x`): `K = K_r L`, `P =
/// T P_r T'`, `S = L' S_r L`, warm-started by `T' S T`.
fn solve_pass_shaped(
    p: &Params,
    eq: &Equivalent,
    regime: Regime,
    care_settings: &CareSettings,
    riccati: Option<&DMatrix<f64>>,
    iteration: usize,
) -> Result<Pass, ModelError> {
    let sys = System::new(p, eq);
    let (t, l) = reduction(regime, eq).unwrap_or_else(|| {
        (
            DMatrix::identity(STATES, STATES),
            DMatrix::identity(STATES, STATES),
        )
    });
    let r = t.ncols();
    let (n, na) = (STATES + FILTER_STATES, r + FILTER_STATES);
    // T and L of the augmented state: the filter's states are kept as they are.
    let mut ta = DMatrix::<f64>::zeros(n, na);
    ta.view_mut((0, 0), (STATES, r)).copy_from(&t);
    let mut la = DMatrix::<f64>::zeros(na, n);
    la.view_mut((0, 0), (r, STATES)).copy_from(&l);
    for i in 0..FILTER_STATES {
        ta[(STATES + i, r + i)] = 1.0;
        la[(r + i, STATES + i)] = 1.0;
    }
    let project = |v: &[f64]| -> Vec<f64> {
        (0..r)
            .map(|j| (0..STATES).map(|i| v[i] * t[(i, j)]).sum())
            .collect()
    };
    let m = p.vehicle.sprung_mass;
    let (a, g, weighted) = crate::iso::shaped_plant(
        &(&l * &sys.f * &t),
        &(&l * &sys.g),
        &project(sys.f_row.as_slice()),
        1.0 / m,
    );
    let pad = |v: Vec<f64>| {
        let mut v = v;
        v.resize(na, 0.0);
        v
    };
    let (e_q, e_t) = (
        pad(project(sys.e_q.as_slice())),
        pad(project(sys.e_t.as_slice())),
    );
    let w = &p.weights;
    // As in System::new, a weight of zero leaves its term out (0 * inf is NaN).
    let term = |product: f64, weight: f64| if weight == 0.0 { 0.0 } else { product * weight };
    let q = DMatrix::from_fn(na, na, |i, j| {
        term(weighted[i] * weighted[j], w.rho1)
            + term(e_q[i] * e_q[j], w.rho2)
            + term(e_t[i] * e_t[j], w.rho3)
    });
    if !q.iter().all(|v| v.is_finite()) {
        return Err(ModelError::Solver {
            stage: "Riccati equation of the plant with the ISO 2631 weighting",
            iteration,
            source: SolverError::Overflow {
                what: "the performance index's weights A",
            },
        });
    }
    let b = DMatrix::from_element(1, 1, w.rho4);
    let mut noise = DMatrix::<f64>::zeros(na, na);
    noise
        .view_mut((0, 0), (r, r))
        .copy_from(&(&l * sys.noise() * l.transpose()));
    let start = riccati.map(|s| ta.transpose() * s * &ta);
    let (sol, cov) = care_lyap(
        &a,
        &g,
        &q,
        &b,
        None,
        &noise,
        &CareSettings {
            warm_start: start,
            ..care_settings.clone()
        },
    )
    .map_err(|source| {
        solver_error(
            "Riccati equation and closed-loop covariance with the ISO 2631 weighting",
            iteration,
            p,
            eq,
            source,
        )
    })?;
    let mut full = &ta * &cov.p * ta.transpose();
    full = (&full + full.transpose()) * 0.5;
    Ok(Pass {
        sys: Some(sys),
        solver: SolverReport::of_care(&sol).worst(SolverReport::of_lyap(&cov)),
        gain: Some(&sol.k * &la),
        riccati: Some(la.transpose() * &sol.x * &la),
        cov: full,
    })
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

/// `v' P v`, at least zero.
pub(crate) fn quadratic(v: &[f64], p: &DMatrix<f64>) -> f64 {
    let mut s = 0.0;
    for (i, vi) in v.iter().enumerate() {
        for (j, vj) in v.iter().enumerate() {
            s += vi * p[(i, j)] * vj;
        }
    }
    s.max(0.0)
}

/// J1-J4 and J of a frequency-shaped design from the covariance of its loop, with
/// `J = rho1 E[a_w^2] + rho2 J2 + rho3 J3 + rho4 J4`, the index it minimizes.
fn loop_metrics(l: &WeightedLoop, cov: &DMatrix<f64>, p: &Params) -> Metrics {
    let (j1, j2, j3, j4) = (
        quadratic(&l.acceleration, cov),
        quadratic(&l.stroke, cov),
        quadratic(&l.tyre_deflection, cov),
        quadratic(&l.control, cov),
    );
    let w = &p.weights;
    let aw = quadratic(&l.weighted_acceleration, cov);
    Metrics {
        j1,
        j2,
        j3,
        j4,
        j: w.rho1 * aw + w.rho2 * j2 + w.rho3 * j3 + w.rho4 * j4,
    }
}

/// J1-J4 and J from the covariance (docs/model.md section 9).
pub fn metrics(sys: &System, p: &Params, gain: &[f64; STATES], cov: &DMatrix<f64>) -> Metrics {
    let quad = |v: &[f64]| quadratic(v, cov);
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
            (
                "rms_weighted_acceleration",
                Some(self.iso.rms_weighted_acceleration()),
            ),
            ("dynamic_load_ratio", Some(self.iso.dynamic_load_ratio)),
            ("lift_off_probability", Some(self.iso.lift_off_probability)),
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

#[cfg(test)]
mod tests {
    use super::{
        decided, evaluate, evaluate_from, evaluate_from_in, Equivalent, Secants, Settings,
        SolverReport, Status, WarmStart, EXTRAPOLATION, PREDICTION_ORDER,
    };
    use crate::params::{Control, ModelKind, Params};
    use nalgebra::DMatrix;
    use ridelab_solver::Status as Solver;

    #[test]
    fn the_extrapolation_weights_continue_a_polynomial_of_their_degree() {
        // p(t) = 3 - 2 t + t^2 / 2 - t^3 / 8 + ..., truncated to degree k.
        let c: [f64; PREDICTION_ORDER + 1] = std::array::from_fn(|d| {
            if d == 0 {
                3.0
            } else {
                -2.0 * (-0.25f64).powi(d as i32 - 1)
            }
        });
        for k in 1..=PREDICTION_ORDER {
            let p = |t: f64| (0..=k).map(|d| c[d] * t.powi(d as i32)).sum::<f64>();
            let w = &EXTRAPOLATION[k - 1][..=k];
            let next: f64 = w.iter().enumerate().map(|(j, w)| w * p(j as f64)).sum();
            let exact = p((k + 1) as f64);
            assert!(
                (next - exact).abs() <= 1e-12 * exact.abs().max(1.0),
                "k = {k}: {next}"
            );
            // One degree more is not continued exactly.
            let q = |t: f64| p(t) + t.powi(k as i32 + 1);
            let next: f64 = w.iter().enumerate().map(|(j, w)| w * q(j as f64)).sum();
            assert!((next - q((k + 1) as f64)).abs() > 0.5, "k = {k}");
        }
    }

    /// Fixed points at rho2 = `rho2s` whose coefficients and Riccati solution are cubic in
    /// the index.
    fn history(rho2s: &[f64]) -> Vec<WarmStart> {
        rho2s
            .iter()
            .enumerate()
            .map(|(i, &rho2)| {
                let t = i as f64;
                let coefficients = [
                    500.0 + 10.0 * t + t * t * t,
                    0.5 - 0.01 * t * t,
                    2.0 + 0.1 * t,
                ];
                fixed_point(at(rho2), coefficients, 1.0 + t * t * t)
            })
            .collect()
    }

    /// The fixed point of active control at `params` with coefficients `[c_eq, c_h, k_h]`
    /// and every entry of the Riccati solution `x`.
    fn fixed_point(params: Params, [c_eq, c_h, k_h]: [f64; 3], x: f64) -> WarmStart {
        WarmStart {
            control: Control::Active,
            model: ModelKind::Nonlinear,
            params,
            values: crate::params::values(&params),
            equivalent: Equivalent { c_eq, c_h, k_h },
            riccati: Some(DMatrix::from_element(6, 6, x)),
            predicted: false,
            order: 0,
            secants: Secants::default(),
        }
    }

    fn at(rho2: f64) -> Params {
        let mut p = Params::default();
        p.weights.rho2 = rho2;
        p
    }

    #[test]
    fn a_prediction_is_of_the_highest_order_at_which_the_designs_are_evenly_spaced() {
        let geometric = [1e3, 1.2e3, 1.44e3, 1.728e3];
        let next = at(1.728e3 * 1.2);
        // Four evenly spaced designs: the cubic, exactly.
        let p = WarmStart::predicted(&history(&geometric), &next).unwrap();
        assert!(p.predicted);
        assert!((p.equivalent.c_eq - (500.0 + 40.0 + 64.0)).abs() < 1e-9);
        assert!((p.equivalent.c_h - (0.5 - 0.16)).abs() < 1e-12);
        assert!((p.riccati.unwrap()[(2, 3)] - 65.0).abs() < 1e-9);
        // The next design off the progression: no order fits, the last fixed point as is.
        let off = WarmStart::predicted(&history(&geometric), &at(2.5e3)).unwrap();
        assert!(!off.predicted);
        assert_eq!(off.equivalent, history(&geometric)[3].equivalent);
        // The oldest design off the progression: order 2, through the last three.
        let mut uneven = geometric;
        uneven[0] = 0.9e3;
        let h = history(&uneven);
        let p = WarmStart::predicted(&h, &next).unwrap();
        let quadratic: f64 = [1.0, -3.0, 3.0]
            .iter()
            .zip(&h[1..])
            .map(|(w, s)| w * s.equivalent.c_eq)
            .sum();
        assert!(p.predicted);
        assert!((p.equivalent.c_eq - quadratic).abs() < 1e-9);
        // One fixed point: itself; none: no start.
        assert!(!WarmStart::predicted(&h[3..], &next).unwrap().predicted);
        assert!(WarmStart::predicted(&[], &next).is_none());
        // A coefficient that would change sign lowers the order until it does not.
        let mut h = history(&geometric);
        for (i, s) in h.iter_mut().enumerate() {
            s.equivalent.k_h = [4.0, 3.0, 2.0, 1.0][i];
        }
        let p = WarmStart::predicted(&h, &next).unwrap();
        assert!(!p.predicted);
        assert_eq!(p.equivalent.k_h, 1.0);
    }

    /// The fixed point at row `r` (rho3 = 1e3 1.5^r) and column `c` (rho2 = 1e3 1.2^c) of a
    /// grid whose coefficients and Riccati solution are `a(r) b(c)`: quadratic across the
    /// rows, exponential along them (which no polynomial along a row continues exactly).
    fn grid_point(r: usize, c: usize) -> WarmStart {
        let mut params = Params::default();
        params.weights.rho3 = 1e3 * 1.5_f64.powi(r as i32);
        params.weights.rho2 = 1e3 * 1.2_f64.powi(c as i32);
        let t = r as f64;
        let f = (1.0 + 0.1 * t + 0.02 * t * t) * (0.3 * c as f64).exp();
        fixed_point(params, [500.0 * f, 0.5 * f, 2.0 * f], 7.0 * f)
    }

    #[test]
    fn a_row_start_corrected_by_the_rows_before_continues_their_deviations() {
        const C: usize = 5;
        let row = |r: usize| (0..C).map(|c| grid_point(r, c)).collect::<Vec<_>>();
        let along = |r: usize| WarmStart::predicted(&row(r), &grid_point(r, C).params).unwrap();
        let deviation = |r: usize| grid_point(r, C).deviation(Some(&along(r)));
        let (d0, d1, d2) = (deviation(0), deviation(1), deviation(2));
        let target = grid_point(3, C);
        let start = along(3);
        let relative = |s: &WarmStart| (s.equivalent.c_eq / target.equivalent.c_eq - 1.0).abs();
        // Along the row alone the quartic misses the exponential.
        assert!(relative(&start) > 1e-4, "{}", relative(&start));
        // Three rows before: their deviations are quadratic in the row, continued exactly.
        let s = WarmStart::corrected(&start, &target.params, &[&d2, &d1, &d0]).unwrap();
        assert!(s.predicted);
        assert!(relative(&s) < 1e-12, "{}", relative(&s));
        assert!((s.equivalent.k_h / target.equivalent.k_h - 1.0).abs() < 1e-12);
        let x = s.riccati.as_ref().unwrap()[(2, 3)];
        assert!((x / target.riccati.as_ref().unwrap()[(2, 3)] - 1.0).abs() < 1e-12);
        // Fewer rows, lower degrees: closer than the row start, not exact.
        let linear = WarmStart::corrected(&start, &target.params, &[&d2, &d1]).unwrap();
        let constant = WarmStart::corrected(&start, &target.params, &[&d2]).unwrap();
        assert!(relative(&s) < relative(&linear) && relative(&linear) < relative(&constant));
        assert!(relative(&constant) < 0.2 * relative(&start));
        // A row before of another order along its row, or off the progression across the
        // rows: the rows from there on are left out.
        let mut other = d1.clone();
        other.order = Some(start.order - 1);
        let s = WarmStart::corrected(&start, &target.params, &[&d2, &other, &d0]).unwrap();
        assert_eq!(s.equivalent, constant.equivalent);
        let mut off = d0.clone();
        off.values = grid_point(0, C - 1).values;
        let s = WarmStart::corrected(&start, &target.params, &[&d2, &d1, &off]).unwrap();
        assert_eq!(s.equivalent, linear.equivalent);
        // The row before of a design that differs in two parameters, or no row: no
        // correction.
        let mut diagonal = d2.clone();
        diagonal.values = grid_point(2, C - 1).values;
        assert!(WarmStart::corrected(&start, &target.params, &[&diagonal, &d1]).is_none());
        assert!(WarmStart::corrected(&start, &target.params, &[]).is_none());
        // A correction that would change the sign of a coefficient is left out.
        let mut flip = d2.clone();
        flip.equivalent[1] = -10.0 * start.equivalent.c_h;
        assert!(WarmStart::corrected(&start, &target.params, &[&flip]).is_none());
        // Without a start along the row the deviation is the fixed point itself.
        let own = target.deviation(None);
        assert_eq!(own.order, None);
        assert_eq!(own.equivalent[0], target.equivalent.c_eq);
    }

    #[test]
    fn an_evaluation_in_a_spare_system_is_the_same_to_the_bit() {
        let s = Settings::default();
        let mut other = Params::default();
        other.road.velocity = 35.0;
        other.weights.rho2 = 3e3;
        let spare = || {
            let passive = evaluate(&other, Control::Passive, ModelKind::Linear, &s).unwrap();
            Some(passive.system)
        };
        let p = Params::default();
        let mut near = p;
        near.weights.rho2 *= 1.1;
        let neighbour = evaluate(&near, Control::Active, ModelKind::Nonlinear, &s).unwrap();
        let warm = WarmStart::of(&neighbour).unwrap();
        for start in [None, Some(&warm)] {
            for control in [Control::Active, Control::Passive] {
                let model = ModelKind::Nonlinear;
                let fresh = evaluate_from(&p, control, model, &s, start).unwrap();
                let reused = evaluate_from_in(&p, control, model, &s, start, spare()).unwrap();
                assert_eq!(reused.system, fresh.system);
                assert_eq!(reused.covariance, fresh.covariance);
                assert_eq!(reused.riccati, fresh.riccati);
                assert_eq!(reused.gain, fresh.gain);
                assert_eq!(reused.report.iterations, fresh.report.iterations);
            }
        }
    }

    #[test]
    fn an_inaccurate_solve_flags_a_converged_iteration_and_the_worst_report_wins() {
        let good = SolverReport {
            status: Solver::Converged,
            residual: 1e-16,
        };
        let bad = SolverReport {
            status: Solver::Inaccurate,
            residual: 1e-6,
        };
        assert_eq!(decided(Status::Converged, good), Status::Converged);
        assert_eq!(decided(Status::Converged, bad), Status::Inaccurate);
        assert_eq!(decided(Status::MaxIterations, bad), Status::MaxIterations);
        assert_eq!(good.worst(bad), bad);
        assert_eq!(bad.worst(good), bad);
        let larger = SolverReport {
            status: Solver::Converged,
            residual: 1e-12,
        };
        assert_eq!(good.worst(larger).residual, 1e-12);
    }
}
