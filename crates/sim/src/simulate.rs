//! The Monte Carlo driver and its lane kernel: RK4 at a fixed step over the full non-linear
//! equations of docs/model.md section 2, `L` samples side by side, blocks of samples on
//! rayon, statistics reduced in sample order.
//!
//! A *sample-step* is one RK4 step (four evaluations of the right side) of one sample; a run
//! does `samples x steps` of them, burn-in included ([`Simulation::sample_steps`]).
//!
//! The state of a sample is `[y1, y1', y2, y2', z]`; the road height h is an input, given
//! by the generator at the start, middle and end of each step (the stages of RK4). The
//! statistics are taken at the start of each measured step from the first stage, so the
//! acceleration costs no extra evaluation.
//!
//! Determinism: sample i draws every random number it uses from its own xoshiro256++
//! generator, seeded from stream i of ChaCha8 seeded with [`Settings::seed`] (one word a
//! draw) and, for the Ziggurat's rare extra words, from ChaCha8 stream 2^63 + i
//! (`streams.rs`); each lane performs the same IEEE operations whatever the lane
//! count or instruction set (Rust never contracts `a * b + c`; every fused multiply-add is
//! an explicit `mul_add`, correctly rounded everywhere: FMA3 on the vector paths, libm's
//! `fma` on the baseline), the only
//! transcendentals are libm's (`powf` for a Bouc-Wen n other than 1 and 2, and the
//! generators' set-up), and every reduction runs in sample order after the parallel part.
//! The same seed gives the same bits for any thread count and code path.
//!
//! ## Reference
//!
//! Runge-Kutta of order four, e.g. Hairer, Norsett & Wanner (1993), *Solving Ordinary
//! Differential Equations I*, section II.1.

use nalgebra::DMatrix;
use rayon::prelude::*;
use ridelab_model::{evaluate, Control, Evaluation, ModelKind, Params};

use crate::fft::{welch_lanes, Plan};
use crate::normal::Ziggurat;
use crate::road::{Lanes, Shared, BLOCK};
use crate::settings::{Generator, Kernel, Settings, Start};
use crate::stats::Statistics;
use crate::streams::Streams;
use crate::SimError;

/// The largest `dt |lambda|` admitted, with lambda the fastest eigenvalue of the
/// equivalent-linear closed loop (the wheel hop). RK4 is stable up to 2.83 on the imaginary
/// axis; at 1 its amplitude error is below 1% a step. The paper's dt = 0.01 s gives 0.65.
pub const MAX_STEP_RATE: f64 = 1.0;

/// One time window of the drift check.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// Start and end of the window, s.
    pub start: f64,
    pub end: f64,
    pub statistics: Statistics,
}

/// The ensemble statistics over consecutive windows of the measured time: a stationary
/// ensemble has the same values in every window, up to their confidence intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct Drift {
    pub windows: Vec<Window>,
    /// The largest, over the five quantities, of `|ms_last - ms_first| / sqrt(ci_first^2 +
    /// ci_last^2)` on the mean squares: below 1 for a stationary ensemble at 95% (the two
    /// windows' estimates are not independent, so this is a guide, not a test). 0 with one
    /// window.
    pub largest: f64,
}

/// The Welch estimate of the road PSD over the first samples, against its targets.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadPsd {
    /// w, rad/s.
    pub frequency: Vec<f64>,
    /// Two-sided PSD of h, m^2 s/rad, estimated from the road at the steps.
    pub estimate: Vec<f64>,
    /// S_h(w) of docs/model.md section 4.
    pub target: Vec<f64>,
    /// What a road sampled every dt has: S_h folded into the band |w| <= pi/dt (and, for
    /// `shinozuka`, limited to its harmonics' band first). The estimate's expectation, up to
    /// the window's leakage.
    pub sampled_target: Vec<f64>,
    pub samples: usize,
    /// Segment length of the estimate, steps.
    pub segment: usize,
}

/// The result of a Monte Carlo run.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    pub settings: Settings,
    /// Over the measured time (after the burn-in).
    pub statistics: Statistics,
    pub drift: Drift,
    pub psd: Option<RoadPsd>,
    /// The variance the generator's road has in theory (docs/model.md section 10): sigma^2,
    /// or the band-limited value for `shinozuka`.
    pub road_variance: f64,
    /// Steps of each sample, and of its burn-in.
    pub steps: u64,
    pub burn_in_steps: u64,
    /// samples x steps.
    pub sample_steps: u64,
    /// |lambda| of the fastest mode of the equivalent-linear closed loop, rad/s.
    pub fastest_mode: f64,
    /// The sprung-mass acceleration y1'' (m/s^2) of the first [`Settings::traces`]
    /// samples at each measured step (at the step's start), in sample order.
    pub traces: Vec<Vec<f64>>,
}

/// Why a frequency-shaped design is not simulated.
pub const UNSUPPORTED_SHAPED: &str = "Monte Carlo of a frequency-shaped controller \
    (weights.comfort = iso2631) is not supported: the simulation does not run the \
    controller's Wk filter; simulate the raw-comfort design (weights.comfort = raw)";

/// Evaluates the point by equivalent linearization (for its gain and covariance) and
/// simulates it: see [`simulate`].
///
/// # Errors
///
/// The evaluation's errors ([`SimError::Model`]) and [`simulate`]'s.
pub fn simulate_point(
    params: &Params,
    control: Control,
    model: ModelKind,
    linearization: &ridelab_model::Settings,
    settings: &Settings,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Evaluation, Simulation), SimError> {
    settings.validate()?;
    let evaluation = evaluate(params, control, model, linearization)?;
    let simulation = simulate(&evaluation, settings, progress)?;
    Ok((evaluation, simulation))
}

/// Simulates the point of an equivalent-linear evaluation: its parameters (the linear
/// model's are already linear), its gain for active control (`u = -K x`, zero for passive)
/// and its stationary covariance for the start. `progress` is called with the number of
/// sample-steps of each finished block of samples.
///
/// # Errors
///
/// Invalid settings; a step too large for the fastest mode; a sample that diverges.
pub fn simulate(
    evaluation: &Evaluation,
    settings: &Settings,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Simulation, SimError> {
    settings.validate()?;
    if evaluation.filter_gain.is_some() {
        return Err(SimError::Unsupported(UNSUPPORTED_SHAPED));
    }
    let p = &evaluation.params;
    let fastest_mode = fastest_mode(&evaluation.closed_loop());
    if settings.dt * fastest_mode > MAX_STEP_RATE {
        return Err(SimError::StepTooLarge {
            dt: settings.dt,
            frequency: fastest_mode,
            limit: MAX_STEP_RATE / fastest_mode,
        });
    }
    let (steps, burn) = settings.steps();
    let measured = steps - burn;
    let windows = settings.drift_windows as u64;
    let window_ends: Vec<u64> = (1..=windows)
        .map(|w| burn + measured * w / windows)
        .collect();
    let psd_samples = settings.psd.samples.min(settings.samples);
    let mut segment = settings.psd.segment;
    while segment as u64 > measured {
        segment /= 2;
    }
    let psd = (psd_samples > 0 && segment >= 16).then(|| Plan::new(segment, false));
    let ctx = Context {
        consts: Consts::new(p, &evaluation.gain),
        chol: cholesky(&evaluation.covariance),
        start: settings.start,
        shared: Shared::new(&settings.generator, &p.road, settings.dt, 2 * steps),
        seed: settings.seed,
        dt: settings.dt,
        steps,
        burn,
        window_ends,
        psd_samples: if psd.is_some() { psd_samples } else { 0 },
        psd,
        samples: settings.samples,
        traces: settings.traces.min(settings.samples),
    };
    let lanes = lanes(settings.kernel);
    let blocks = settings.samples.div_ceil(lanes);
    let work = || {
        (0..blocks)
            .into_par_iter()
            .map(|b| {
                let out = run(&ctx, b * lanes, settings.kernel);
                progress(((settings.samples - b * lanes).min(lanes) as u64) * steps);
                out
            })
            .collect::<Vec<_>>()
    };
    let results = if settings.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(settings.threads)
            .build()
            .map_err(|_| SimError::InvalidSetting {
                name: "threads",
                value: settings.threads as f64,
                expected: "a thread count the system can start",
            })?
            .install(work)
    } else {
        work()
    };
    let mut samples = Vec::with_capacity(settings.samples);
    for block in results {
        samples.extend(block?);
    }
    Ok(reduce(&ctx, settings, samples, fastest_mode))
}

/// The RMS statistics, the drift windows and the road PSD from the samples, in sample order.
fn reduce(ctx: &Context, settings: &Settings, samples: Vec<SampleOut>, fastest: f64) -> Simulation {
    let measured = (ctx.steps - ctx.burn) as f64;
    let total: Vec<[f64; 5]> = samples
        .iter()
        .map(|s| {
            let mut t = [0.0; 5];
            for w in &s.windows {
                for q in 0..5 {
                    t[q] += w[q];
                }
            }
            t.map(|v| v / measured)
        })
        .collect();
    let statistics = Statistics::from_mean_squares(&total);
    let mut windows = Vec::new();
    let mut start = ctx.burn;
    for (w, &end) in ctx.window_ends.iter().enumerate() {
        let len = (end - start) as f64;
        let per: Vec<[f64; 5]> = samples
            .iter()
            .map(|s| s.windows[w].map(|v| v / len))
            .collect();
        windows.push(Window {
            start: start as f64 * ctx.dt,
            end: end as f64 * ctx.dt,
            statistics: Statistics::from_mean_squares(&per),
        });
        start = end;
    }
    let largest = match (windows.first(), windows.last()) {
        (Some(a), Some(b)) if windows.len() > 1 => a
            .statistics
            .all()
            .iter()
            .zip(b.statistics.all())
            .map(|(x, y)| {
                let spread = x.mean_square_ci95.hypot(y.mean_square_ci95);
                if spread > 0.0 {
                    (y.mean_square - x.mean_square).abs() / spread
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max),
        _ => 0.0,
    };
    let psd = ctx.psd.as_ref().map(|plan| {
        let segment = plan.len();
        let mut estimate = vec![0.0; segment / 2 + 1];
        let mut count = 0;
        for s in samples.iter().filter_map(|s| s.psd.as_ref()) {
            for (e, v) in estimate.iter_mut().zip(s) {
                *e += v;
            }
            count += 1;
        }
        estimate.iter_mut().for_each(|e| *e /= count as f64);
        let road = &ctx.consts.road;
        let frequency: Vec<f64> = (0..=segment / 2)
            .map(|k| 2.0 * std::f64::consts::PI * k as f64 / (segment as f64 * ctx.dt))
            .collect();
        let target = frequency.iter().map(|&w| road.psd(w)).collect();
        let sampled_target = frequency
            .iter()
            .map(|&w| sampled_psd(&settings.generator, road, ctx.dt, w))
            .collect();
        RoadPsd {
            frequency,
            estimate,
            target,
            sampled_target,
            samples: count,
            segment,
        }
    });
    Simulation {
        settings: settings.clone(),
        statistics,
        drift: Drift { windows, largest },
        psd,
        road_variance: Shared::variance(&settings.generator, &ctx.consts.road),
        steps: ctx.steps,
        burn_in_steps: ctx.burn,
        sample_steps: settings.samples as u64 * ctx.steps,
        fastest_mode: fastest,
        traces: samples.into_iter().filter_map(|s| s.trace).collect(),
    }
}

/// The PSD of the generator's road sampled every `dt` at `w` (|w| <= pi/dt).
fn sampled_psd(generator: &Generator, road: &ridelab_model::Road, dt: f64, w: f64) -> f64 {
    match generator {
        Generator::Shinozuka(s) => {
            let period = 2.0 * std::f64::consts::PI / dt;
            let reach = (s.upper / period).ceil() as i64 + 1;
            (-reach..=reach)
                .map(|m| w + m as f64 * period)
                .filter(|v| (s.lower..=s.upper).contains(&v.abs()))
                .map(|v| road.psd(v))
                .sum()
        }
        _ => {
            let a = road.pole() * dt;
            road.variance * dt / (2.0 * std::f64::consts::PI) * a.sinh()
                / (a.cosh() - (w * dt).cos())
        }
    }
}

/// The largest |eigenvalue| of the closed loop (its Frobenius norm, an upper bound, if the
/// Schur form does not converge).
fn fastest_mode(f: &DMatrix<f64>) -> f64 {
    f.clone()
        .try_schur(1e-14, 10_000)
        .map(|s| {
            s.complex_eigenvalues()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max)
        })
        .unwrap_or_else(|| f.norm())
}

/// The Cholesky factor of the covariance in the order [h, y1, y1', y2, y2', z], so that the
/// first deviate fixes the road height and the others draw the vehicle conditionally on it.
/// Semi-definite: a pivot below 1e-12 of its diagonal entry (a state with no variance, as z
/// in the linear model) gets a zero column.
fn cholesky(p: &DMatrix<f64>) -> [[f64; 6]; 6] {
    const ORDER: [usize; 6] = [5, 0, 1, 2, 3, 4];
    let a = |i: usize, j: usize| p[(ORDER[i], ORDER[j])];
    let mut l = [[0.0; 6]; 6];
    for j in 0..6 {
        let d = a(j, j) - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d <= 1e-12 * a(j, j).abs() || d <= 0.0 {
            continue;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..6 {
            l[i][j] = (a(i, j) - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    l
}

/// The Bouc-Wen exponent n, specialized where |z|^(n-1) needs no `powf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exponent {
    One,
    Two,
    General,
}

/// The constants of the right side (docs/model.md section 2).
#[derive(Debug, Clone)]
struct Consts {
    amplitude: f64,
    gamma: f64,
    eta: f64,
    n: f64,
    exponent: Exponent,
    gain: [f64; 6],
    /// The sprung mass's acceleration as one linear form, `y1'' = sum_j a[j] x_j + a[5] h +
    /// a[6] |q'| q'` over `x = [y1, y1', y2, y2', z]`: `-(spring - u) / M` with the gain
    /// folded into the spring's coefficients.
    accel: [f64; 7],
    /// `y2'' = ratio y1'' + tyre (h - y2)`: `ratio = -M / m`, `tyre = kt / m`.
    ratio: f64,
    tyre: f64,
    road: ridelab_model::Road,
}

impl Consts {
    fn new(p: &Params, gain: &[f64; 6]) -> Self {
        let v = &p.vehicle;
        let h = &p.hysteresis;
        Self {
            amplitude: h.amplitude,
            gamma: h.gamma,
            eta: h.eta,
            n: h.exponent,
            exponent: match h.exponent {
                1.0 => Exponent::One,
                2.0 => Exponent::Two,
                _ => Exponent::General,
            },
            gain: *gain,
            accel: {
                let (ak, c, hk, g) = (
                    h.alpha * v.stiffness,
                    v.damping,
                    (1.0 - h.alpha) * v.stiffness,
                    gain,
                );
                let f = -1.0 / v.sprung_mass;
                [
                    f * (ak + g[0]),
                    f * (c + g[1]),
                    f * (g[2] - ak),
                    f * (g[3] - c),
                    f * (hk + g[4]),
                    f * g[5],
                    f * v.quadratic_damping,
                ]
            },
            ratio: -v.sprung_mass / v.unsprung_mass,
            tyre: v.tyre_stiffness / v.unsprung_mass,
            road: p.road,
        }
    }
}

struct Context {
    consts: Consts,
    chol: [[f64; 6]; 6],
    start: Start,
    shared: Shared,
    seed: u64,
    dt: f64,
    steps: u64,
    burn: u64,
    /// Exclusive end step of each drift window.
    window_ends: Vec<u64>,
    psd_samples: usize,
    psd: Option<Plan>,
    samples: usize,
    traces: usize,
}

/// What one sample hands to the reduction.
struct SampleOut {
    /// Sums of the squares of the five quantities over each window's steps.
    windows: Vec<[f64; 5]>,
    psd: Option<Vec<f64>>,
    trace: Option<Vec<f64>>,
}

type Block = Result<Vec<SampleOut>, SimError>;

/// The lane count of a code path (the block size; results do not depend on it).
fn lanes(kernel: Kernel) -> usize {
    match kernel {
        Kernel::Baseline => 4,
        Kernel::Auto => 8,
    }
}

/// Runs the block of samples from `first` on the chosen code path.
fn run(ctx: &Context, first: usize, kernel: Kernel) -> Block {
    #[cfg(target_arch = "x86_64")]
    if kernel == Kernel::Auto {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { block_avx512(ctx, first) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { block_avx2(ctx, first) };
        }
        return by_exponent::<8>(ctx, first);
    }
    match kernel {
        Kernel::Baseline => by_exponent::<4>(ctx, first),
        Kernel::Auto => by_exponent::<8>(ctx, first),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn block_avx512(ctx: &Context, first: usize) -> Block {
    by_exponent::<8>(ctx, first)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn block_avx2(ctx: &Context, first: usize) -> Block {
    by_exponent::<8>(ctx, first)
}

#[inline(always)]
fn by_exponent<const L: usize>(ctx: &Context, first: usize) -> Block {
    match ctx.consts.exponent {
        Exponent::One => block::<L, 1>(ctx, first),
        Exponent::Two => block::<L, 2>(ctx, first),
        Exponent::General => block::<L, 0>(ctx, first),
    }
}

type State<const L: usize> = [[f64; L]; 5];

/// Element-wise operations on lanes, written so that the compiler emits one vector
/// instruction per operation at the width of the code path (each lane's result is the
/// scalar IEEE operation's).
macro_rules! lanes {
    ($l:ident, $e:expr) => {{
        let mut out = [0.0; L];
        for $l in 0..L {
            out[$l] = $e;
        }
        out
    }};
}

/// The right side at one stage: `d = x'` (docs/model.md section 2), in the folded form of
/// [`Consts::accel`]: `y1''` one linear form, `y2''` from it and the tyre, `z'` with `q'`
/// factored out. Products are fused into sums with `mul_add` (correctly rounded, so the
/// same bits on every code path) and the linear form is summed as a tree, which halves
/// the latency of a stage.
#[inline(always)]
fn derivative<const L: usize, const N: u8>(
    k: &Consts,
    s: &State<L>,
    h: &[f64; L],
    d: &mut State<L>,
) {
    let a = &k.accel;
    let [y1, v1, y2, v2, z] = s;
    let qd = lanes!(l, v1[l] - v2[l]);
    let aqd = lanes!(l, qd[l].abs());
    let acc = lanes!(
        l,
        (v1[l].mul_add(a[1], a[0] * y1[l]) + v2[l].mul_add(a[3], a[2] * y2[l]))
            + (h[l].mul_add(a[5], a[4] * z[l]) + a[6] * (aqd[l] * qd[l]))
    );
    d[0] = *v1;
    d[1] = acc;
    d[2] = *v2;
    d[3] = lanes!(l, acc[l].mul_add(k.ratio, k.tyre * (h[l] - y2[l])));
    let az = lanes!(l, z[l].abs());
    // z' = q' (A - eta |z|^n) - gamma |q'| z |z|^(n-1).
    d[4] = match N {
        1 => lanes!(
            l,
            qd[l].mul_add(
                az[l].mul_add(-k.eta, k.amplitude),
                -k.gamma * (aqd[l] * z[l])
            )
        ),
        2 => lanes!(
            l,
            qd[l].mul_add(
                (z[l] * z[l]).mul_add(-k.eta, k.amplitude),
                -k.gamma * ((aqd[l] * z[l]) * az[l])
            )
        ),
        _ => {
            let power = lanes!(l, az[l].powf(k.n - 1.0));
            lanes!(
                l,
                qd[l].mul_add(
                    (power[l] * az[l]).mul_add(-k.eta, k.amplitude),
                    -k.gamma * ((aqd[l] * z[l]) * power[l])
                )
            )
        }
    };
}

/// The control force `u = -K [x, h]`, summed as a tree of fused products.
#[inline(always)]
fn force<const L: usize>(k: &Consts, s: &State<L>, h: &[f64; L]) -> [f64; L] {
    let g = &k.gain;
    let [y1, v1, y2, v2, z] = s;
    lanes!(
        l,
        -((v1[l].mul_add(g[1], g[0] * y1[l]) + v2[l].mul_add(g[3], g[2] * y2[l]))
            + h[l].mul_add(g[5], g[4] * z[l]))
    )
}

/// `out = s + f d`, fused.
#[inline(always)]
fn axpy<const L: usize>(s: &State<L>, f: f64, d: &State<L>, out: &mut State<L>) {
    for i in 0..5 {
        out[i] = lanes!(l, d[i][l].mul_add(f, s[i][l]));
    }
}

/// `acc += 2 d`, fused.
#[inline(always)]
fn accumulate_twice<const L: usize>(acc: &mut State<L>, d: &State<L>) {
    for i in 0..5 {
        acc[i] = lanes!(l, d[i][l].mul_add(2.0, acc[i][l]));
    }
}

/// `acc += d`.
#[inline(always)]
fn accumulate<const L: usize>(acc: &mut State<L>, d: &State<L>) {
    for i in 0..5 {
        acc[i] = lanes!(l, acc[i][l] + d[i][l]);
    }
}

/// Simulates samples `first .. first + L` (those past the last are simulated and dropped).
#[inline(always)]
fn block<const L: usize, const N: u8>(ctx: &Context, first: usize) -> Block {
    let k = &ctx.consts;
    let dt = ctx.dt;
    let mut streams = Streams::<L>::new(ctx.seed, first);
    let (mut road, h0) = Lanes::<L>::new(&ctx.shared, &mut streams, dt);
    let mut s: State<L> = [[0.0; L]; 5];
    if ctx.start == Start::Stationary {
        let c = &ctx.chol;
        let z = Ziggurat::get();
        let mut deviates = [[0.0; L]; 6];
        for d in deviates.iter_mut().skip(1) {
            *d = z.sample_lanes(&mut streams);
        }
        for l in 0..L {
            let mut xi: [f64; 6] = std::array::from_fn(|i| deviates[i][l]);
            xi[0] = if c[0][0] > 0.0 { h0[l] / c[0][0] } else { 0.0 };
            for i in 1..6 {
                s[i - 1][l] = (0..=i).map(|j| c[i][j] * xi[j]).sum();
            }
        }
    }
    let count = ctx.samples.saturating_sub(first).min(L);
    let mut sums = vec![[[0.0; L]; 5]; ctx.window_ends.len()];
    let mut window = 0;
    let recorded = ctx.psd_samples.saturating_sub(first).min(L);
    // Each record with its own capacity (`vec![v; n]` would clone v without it).
    let measured = (ctx.steps - ctx.burn) as usize;
    let mut series: Vec<Vec<f64>> = (0..recorded)
        .map(|_| Vec::with_capacity(measured))
        .collect();
    let traced = ctx.traces.saturating_sub(first).min(L);
    let mut traces: Vec<Vec<f64>> = (0..traced).map(|_| Vec::with_capacity(measured)).collect();
    let mut h = [[0.0; L]; BLOCK + 1];
    h[0] = h0;
    // The stages' slopes are summed as they come (`acc = k1 + 2 k2 + 2 k3 + k4`), so that
    // only the state, the stage point, the slope and the sum are live.
    let (mut slope, mut stage): (State<L>, State<L>) = ([[0.0; L]; 5], [[0.0; L]; 5]);
    let (half, sixth) = (0.5 * dt, dt / 6.0);
    let mut step = 0u64;
    while step < ctx.steps {
        let n = (BLOCK as u64 / 2).min(ctx.steps - step) as usize;
        road.fill(&ctx.shared, &mut streams, &mut h[1..=2 * n]);
        for i in 0..n {
            let j = step + i as u64;
            derivative::<L, N>(k, &s, &h[2 * i], &mut slope);
            if j >= ctx.burn {
                if j == ctx.window_ends[window] {
                    window += 1;
                }
                let sum = &mut sums[window];
                let road_h = &h[2 * i];
                let u = force(k, &s, road_h);
                let stroke = lanes!(l, s[0][l] - s[2][l]);
                let tyre = lanes!(l, s[2][l] - road_h[l]);
                sum[0] = lanes!(l, slope[1][l].mul_add(slope[1][l], sum[0][l]));
                sum[1] = lanes!(l, stroke[l].mul_add(stroke[l], sum[1][l]));
                sum[2] = lanes!(l, tyre[l].mul_add(tyre[l], sum[2][l]));
                sum[3] = lanes!(l, u[l].mul_add(u[l], sum[3][l]));
                sum[4] = lanes!(l, road_h[l].mul_add(road_h[l], sum[4][l]));
                for (l, record) in series.iter_mut().enumerate() {
                    record.push(road_h[l]);
                }
                for (l, record) in traces.iter_mut().enumerate() {
                    record.push(slope[1][l]);
                }
            }
            let mut acc = slope;
            axpy(&s, half, &slope, &mut stage);
            derivative::<L, N>(k, &stage, &h[2 * i + 1], &mut slope);
            accumulate_twice(&mut acc, &slope);
            axpy(&s, half, &slope, &mut stage);
            derivative::<L, N>(k, &stage, &h[2 * i + 1], &mut slope);
            accumulate_twice(&mut acc, &slope);
            axpy(&s, dt, &slope, &mut stage);
            derivative::<L, N>(k, &stage, &h[2 * i + 2], &mut slope);
            accumulate(&mut acc, &slope);
            let previous = s;
            axpy(&previous, sixth, &acc, &mut s);
        }
        h[0] = h[2 * n];
        step += n as u64;
        if let Some(l) = (0..count).find(|&l| !s.iter().all(|q| q[l].is_finite())) {
            return Err(SimError::Diverged {
                sample: first + l,
                time: step as f64 * dt,
            });
        }
    }
    // A loop, not a closure, so that the estimate is compiled into this code path.
    let mut psd = Vec::with_capacity(series.len());
    if let Some(plan) = &ctx.psd {
        for x in &series {
            psd.push(welch_lanes::<L>(x, plan.len(), dt, plan));
        }
    }
    let mut psd = psd.into_iter();
    let mut traces = traces.into_iter();
    Ok((0..count)
        .map(|l| SampleOut {
            trace: traces.next(),
            windows: sums
                .iter()
                .map(|w| std::array::from_fn(|q| w[q][l]))
                .collect(),
            psd: if l < recorded { psd.next() } else { None },
        })
        .collect())
}
