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
use crate::road::{Lanes, Pool, Pools, Shared, BLOCK};
use crate::settings::{Generator, Kernel, Settings, Start};
use crate::stats::Statistics;
use crate::streams::Streams;
#[cfg(target_arch = "x86_64")]
use crate::vector::Avx2x4;
use crate::vector::{Portable, Vector};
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
    let path = Path::of(settings.kernel);
    let lanes = path.lanes();
    let blocks = settings.samples.div_ceil(lanes);
    let pools = Pools::default();
    let work = || {
        (0..blocks)
            .into_par_iter()
            .map_init(
                || pools.lease(),
                |lease, b| {
                    let out = run(&ctx, b * lanes, path, &mut lease.pool);
                    progress(((settings.samples - b * lanes).min(lanes) as u64) * steps);
                    out
                },
            )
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

/// The code path a run takes, decided once (the block size is its lane count; results do
/// not depend on either).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    /// AVX2 and FMA3 intrinsics, 4 lanes: only where the CPU has both.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// Element-wise lanes, 8 of them.
    Portable,
}

impl Path {
    fn of(kernel: Kernel) -> Self {
        #[cfg(target_arch = "x86_64")]
        if kernel == Kernel::Auto
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            return Self::Avx2;
        }
        let _ = kernel;
        Self::Portable
    }

    fn lanes(self) -> usize {
        match self {
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => 4,
            Self::Portable => 8,
        }
    }
}

/// Runs the block of samples from `first` on the path.
fn run(ctx: &Context, first: usize, path: Path, pool: &mut Pool) -> Block {
    match path {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Path::of` chose this path after detecting AVX2 and FMA.
        Path::Avx2 => unsafe { block_avx2(ctx, first, pool) },
        Path::Portable => by_exponent::<8, _>(ctx, first, Portable([0.0; 8]), pool),
    }
}

/// The AVX2 path, four lanes in one register (CPUs with AVX-512 take it too). Eight lanes
/// in two registers, two independent chains, measured 6% slower: their 30 live vectors
/// spill from Zen's 16 registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn block_avx2(ctx: &Context, first: usize, pool: &mut Pool) -> Block {
    // SAFETY: this function runs only where the CPU has AVX2 and FMA (its contract).
    let zero = unsafe { Avx2x4::zero() };
    by_exponent::<4, _>(ctx, first, zero, pool)
}

#[inline(always)]
fn by_exponent<const L: usize, V: Vector<L>>(
    ctx: &Context,
    first: usize,
    zero: V,
    pool: &mut Pool,
) -> Block {
    match ctx.consts.exponent {
        Exponent::One => block::<L, 1, V>(ctx, first, zero, pool),
        Exponent::Two => block::<L, 2, V>(ctx, first, zero, pool),
        Exponent::General => block::<L, 0, V>(ctx, first, zero, pool),
    }
}

/// `[y1, y1', y2, y2', z]` of the lanes.
type State<V> = [V; 5];

/// [`Consts`] in every lane of the code path's vectors.
#[derive(Clone, Copy)]
struct Splat<V> {
    accel: [V; 7],
    ratio: V,
    tyre: V,
    amplitude: V,
    neg_eta: V,
    neg_gamma: V,
    /// `-K`.
    neg_gain: [V; 6],
    exponent: f64,
}

impl<V: Copy> Splat<V> {
    #[inline(always)]
    fn new<const L: usize>(k: &Consts, zero: V) -> Self
    where
        V: Vector<L>,
    {
        let v = |x: f64| zero.splat(x);
        Self {
            accel: k.accel.map(v),
            ratio: v(k.ratio),
            tyre: v(k.tyre),
            amplitude: v(k.amplitude),
            neg_eta: v(-k.eta),
            neg_gamma: v(-k.gamma),
            neg_gain: k.gain.map(|g| v(-g)),
            exponent: k.n,
        }
    }
}

/// The right side at one stage: `d = x'` (docs/model.md section 2), in the folded form of
/// [`Consts::accel`]: `y1''` one linear form, `y2''` from it and the tyre, `z'` with `q'`
/// factored out. Products are fused into sums with `mul_add` (rounded once, so the same
/// bits on every code path) and the linear form is summed as a tree, which shortens a
/// stage's dependency chain.
#[inline(always)]
fn derivative<const L: usize, const N: u8, V: Vector<L>>(
    k: &Splat<V>,
    s: &State<V>,
    h: V,
) -> State<V> {
    let a = &k.accel;
    let [y1, v1, y2, v2, z] = *s;
    let qd = v1 - v2;
    let aqd = qd.abs();
    let acc = (v1.mul_add(a[1], a[0] * y1) + v2.mul_add(a[3], a[2] * y2))
        + (h.mul_add(a[5], a[4] * z) + a[6] * (aqd * qd));
    let tyre = acc.mul_add(k.ratio, k.tyre * (h - y2));
    let az = z.abs();
    // z' = q' (A - eta |z|^n) - gamma |q'| z |z|^(n-1).
    let dz = match N {
        1 => qd.mul_add(az.mul_add(k.neg_eta, k.amplitude), k.neg_gamma * (aqd * z)),
        2 => qd.mul_add(
            (z * z).mul_add(k.neg_eta, k.amplitude),
            k.neg_gamma * ((aqd * z) * az),
        ),
        _ => {
            let power = az.map(|x| x.powf(k.exponent - 1.0));
            qd.mul_add(
                (power * az).mul_add(k.neg_eta, k.amplitude),
                k.neg_gamma * ((aqd * z) * power),
            )
        }
    };
    [v1, acc, v2, tyre, dz]
}

/// The control force `u = -K [x, h]`, summed as a tree of fused products.
#[inline(always)]
fn force<const L: usize, V: Vector<L>>(k: &Splat<V>, s: &State<V>, h: V) -> V {
    let g = &k.neg_gain;
    let [y1, v1, y2, v2, z] = *s;
    (v1.mul_add(g[1], g[0] * y1) + v2.mul_add(g[3], g[2] * y2)) + h.mul_add(g[5], g[4] * z)
}

/// `s + f d`, fused.
#[inline(always)]
fn axpy<const L: usize, V: Vector<L>>(s: &State<V>, f: V, d: &State<V>) -> State<V> {
    std::array::from_fn(|i| d[i].mul_add(f, s[i]))
}

/// Simulates samples `first .. first + L` (those past the last are simulated and dropped)
/// on the vectors of `zero`'s type.
#[inline(always)]
fn block<const L: usize, const N: u8, V: Vector<L>>(
    ctx: &Context,
    first: usize,
    zero: V,
    pool: &mut Pool,
) -> Block {
    let k = Splat::new(&ctx.consts, zero);
    let dt = ctx.dt;
    let mut streams = Streams::<L>::new(ctx.seed, first);
    let (mut road, h0) = Lanes::<L>::new(&ctx.shared, &mut streams, dt, pool);
    let mut start: [[f64; L]; 5] = [[0.0; L]; 5];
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
                start[i - 1][l] = (0..=i).map(|j| c[i][j] * xi[j]).sum();
            }
        }
    }
    let mut s: State<V> = start.map(|x| zero.load(&x));
    let count = ctx.samples.saturating_sub(first).min(L);
    let mut sums = vec![[zero; 5]; ctx.window_ends.len()];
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
    let (half, sixth, two) = (zero.splat(0.5 * dt), zero.splat(dt / 6.0), zero.splat(2.0));
    let full = zero.splat(dt);
    let mut step = 0u64;
    while step < ctx.steps {
        let n = (BLOCK as u64 / 2).min(ctx.steps - step) as usize;
        road.fill(&ctx.shared, &mut streams, &mut h[1..=2 * n]);
        for i in 0..n {
            let j = step + i as u64;
            let (h_start, h_mid, h_end) = (
                zero.load(&h[2 * i]),
                zero.load(&h[2 * i + 1]),
                zero.load(&h[2 * i + 2]),
            );
            // The stages' slopes are summed as they come (`acc = k1 + 2 k2 + 2 k3 + k4`),
            // so that only the state, the stage point and the sum are live.
            let slope = derivative::<L, N, V>(&k, &s, h_start);
            if j >= ctx.burn {
                if j == ctx.window_ends[window] {
                    window += 1;
                }
                let sum = &mut sums[window];
                let u = force(&k, &s, h_start);
                let stroke = s[0] - s[2];
                let tyre = s[2] - h_start;
                sum[0] = slope[1].mul_add(slope[1], sum[0]);
                sum[1] = stroke.mul_add(stroke, sum[1]);
                sum[2] = tyre.mul_add(tyre, sum[2]);
                sum[3] = u.mul_add(u, sum[3]);
                sum[4] = h_start.mul_add(h_start, sum[4]);
                for (l, record) in series.iter_mut().enumerate() {
                    record.push(h[2 * i][l]);
                }
                if !traces.is_empty() {
                    let acceleration = slope[1].to_array();
                    for (l, record) in traces.iter_mut().enumerate() {
                        record.push(acceleration[l]);
                    }
                }
            }
            let mut acc = slope;
            let slope = derivative::<L, N, V>(&k, &axpy(&s, half, &slope), h_mid);
            acc = axpy(&acc, two, &slope);
            let slope = derivative::<L, N, V>(&k, &axpy(&s, half, &slope), h_mid);
            acc = axpy(&acc, two, &slope);
            let slope = derivative::<L, N, V>(&k, &axpy(&s, full, &slope), h_end);
            // `1 * d` is `d`: a plain sum.
            acc = std::array::from_fn(|q| acc[q] + slope[q]);
            s = axpy(&s, sixth, &acc);
        }
        h[0] = h[2 * n];
        step += n as u64;
        let state = s.map(V::to_array);
        if let Some(l) = (0..count).find(|&l| !state.iter().all(|q| q[l].is_finite())) {
            return Err(SimError::Diverged {
                sample: first + l,
                time: step as f64 * dt,
            });
        }
    }
    road.recycle(pool);
    let sums: Vec<[[f64; L]; 5]> = sums.iter().map(|w| w.map(V::to_array)).collect();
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
