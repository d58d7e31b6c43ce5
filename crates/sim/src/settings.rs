//! The settings of a Monte Carlo run: number of samples, duration, burn-in, step, road
//! generator, seed, start, drift windows and the road PSD estimate (docs/model.md section
//! 10).

use crate::SimError;

/// The paper's harmonic superposition (docs/model.md section 10, Shinozuka 1972).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shinozuka {
    /// N, the number of harmonics (paper: 1000).
    pub harmonics: usize,
    /// w_l, rad/s (paper: 0).
    pub lower: f64,
    /// w_u, rad/s (paper: 2 pi 50).
    pub upper: f64,
    /// The width dw' of the uniform frequency jitter as a share of dw (paper: 0.05).
    pub jitter: f64,
}

impl Default for Shinozuka {
    fn default() -> Self {
        Self {
            harmonics: 1000,
            lower: 0.0,
            upper: 2.0 * std::f64::consts::PI * 50.0,
            jitter: 0.05,
        }
    }
}

/// How the road height is generated at the integrator's stages (every half step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Generator {
    /// The first-order road as an Ornstein-Uhlenbeck process sampled exactly every half
    /// step: `h(t + dt/2) = e^(-aV dt/2) h(t) + sigma sqrt(1 - e^(-aV dt)) xi`.
    Exact,
    /// The spectral representation by FFT (Shinozuka & Deodatis 1991) of the road sampled
    /// every half step, with a period longer than the simulated time.
    Fft,
    /// The paper's harmonic superposition of the white noise, filtered exactly.
    Shinozuka(Shinozuka),
}

impl Generator {
    /// `exact`, `fft`, `shinozuka`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Fft => "fft",
            Self::Shinozuka(_) => "shinozuka",
        }
    }

    /// The paper's: `Shinozuka` with N = 1000, w_l = 0, w_u = 2 pi 50 rad/s, jitter 0.05.
    pub fn default_paper() -> Self {
        Self::Shinozuka(Shinozuka::default())
    }

    /// The generator of that name, with the paper's settings for `shinozuka`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "exact" => Some(Self::Exact),
            "fft" => Some(Self::Fft),
            "shinozuka" => Some(Self::Shinozuka(Shinozuka::default())),
            _ => None,
        }
    }
}

/// The initial state of each sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// A draw from the equivalent-linear stationary covariance P of the point, conditioned
    /// on the road height the generator starts from.
    Stationary,
    /// The vehicle at rest (all states zero); the road from its generator. Needs a burn-in
    /// of minutes: the hysteretic mode's time constant is 25-60 s.
    Rest,
}

/// Which SIMD code path runs the lanes. Every path gives the same bits (each lane performs
/// the same sequence of IEEE operations, every fused multiply-add an explicit, correctly
/// rounded `mul_add`); the choice is for tests and benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The best the CPU offers, detected once at run time: AVX2 and FMA3 intrinsics, 4 lanes;
    /// without them the baseline.
    Auto,
    /// Element-wise lanes compiled for baseline x86-64 (SSE2) or the target's default, 8
    /// lanes (`mul_add` from libm's `fma`).
    Baseline,
}

/// The Welch estimate of the road PSD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsdSettings {
    /// The number of samples whose road enters the estimate (the first ones); 0 for none.
    pub samples: usize,
    /// Segment length in steps, a power of two; shortened to the largest power of two that
    /// fits the measured time.
    pub segment: usize,
}

impl Default for PsdSettings {
    fn default() -> Self {
        Self {
            samples: 64,
            segment: 1024,
        }
    }
}

/// Everything a Monte Carlo run needs besides the point.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Independent sample functions (default 1000, the paper's).
    pub samples: usize,
    /// Simulated time of each sample including the burn-in, s (default 100).
    pub duration: f64,
    /// Time at the start of each sample left out of the statistics, s (default 10).
    pub burn_in: f64,
    /// RK4 step, s (default 0.01, the paper's).
    pub dt: f64,
    /// Road generator (default: `Shinozuka` with the paper's settings).
    pub generator: Generator,
    /// Seed of the random streams; sample i draws from a xoshiro256++ generator seeded from
    /// stream i of ChaCha8 seeded with it.
    pub seed: u64,
    pub start: Start,
    /// The measured time is split into this many windows of equal length for the drift
    /// check (default 4).
    pub drift_windows: usize,
    pub psd: PsdSettings,
    pub kernel: Kernel,
    /// Worker threads: 0 for rayon's global pool (default), else a pool of that size.
    pub threads: usize,
    /// Record the sprung-mass acceleration of the first `traces` samples at every measured
    /// step ([`crate::Simulation::traces`]: for filtering outside, e.g. by ISO 2631 Wk);
    /// default 0.
    pub traces: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            samples: 1000,
            duration: 100.0,
            burn_in: 10.0,
            dt: 0.01,
            generator: Generator::Shinozuka(Shinozuka::default()),
            seed: 0,
            start: Start::Stationary,
            drift_windows: 4,
            psd: PsdSettings::default(),
            kernel: Kernel::Auto,
            threads: 0,
            traces: 0,
        }
    }
}

/// The largest number of steps of one sample.
pub const MAX_STEPS: u64 = 1 << 26;

/// The largest number of harmonics of the `shinozuka` generator.
pub const MAX_HARMONICS: usize = 1 << 20;

fn invalid(name: &'static str, value: f64, expected: &'static str) -> SimError {
    SimError::InvalidSetting {
        name,
        value,
        expected,
    }
}

impl Settings {
    /// The number of steps of each sample and of its burn-in.
    pub fn steps(&self) -> (u64, u64) {
        let total = (self.duration / self.dt).round() as u64;
        let burn = (self.burn_in / self.dt).round() as u64;
        (total, burn)
    }

    /// Checks every field (the step against the dynamics is checked with the point).
    ///
    /// # Errors
    ///
    /// `InvalidSetting` naming the first offending field.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.samples < 2 {
            return Err(invalid(
                "samples",
                self.samples as f64,
                "at least 2 samples (a confidence interval needs two)",
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(invalid("dt", self.dt, "a finite step > 0 s"));
        }
        if !(self.burn_in.is_finite() && self.burn_in >= 0.0) {
            return Err(invalid("burn_in", self.burn_in, "a finite time >= 0 s"));
        }
        if !self.duration.is_finite() || self.duration <= self.burn_in {
            return Err(invalid(
                "duration",
                self.duration,
                "a finite time longer than the burn-in",
            ));
        }
        let (total, burn) = self.steps();
        if total > MAX_STEPS {
            return Err(invalid(
                "duration",
                self.duration,
                "at most 2^26 steps of dt per sample",
            ));
        }
        if total < burn + 2 {
            return Err(invalid(
                "duration",
                self.duration,
                "at least two steps of dt after the burn-in",
            ));
        }
        if self.drift_windows == 0 || self.drift_windows as u64 > total - burn {
            return Err(invalid(
                "drift_windows",
                self.drift_windows as f64,
                "at least 1 window, at most one per measured step",
            ));
        }
        if let Generator::Shinozuka(s) = &self.generator {
            if s.harmonics == 0 || s.harmonics > MAX_HARMONICS {
                return Err(invalid(
                    "harmonics",
                    s.harmonics as f64,
                    "1 to 2^20 harmonics",
                ));
            }
            if !(s.lower.is_finite() && s.lower >= 0.0) {
                return Err(invalid("lower", s.lower, "a finite frequency >= 0 rad/s"));
            }
            if !(s.upper.is_finite() && s.upper > s.lower) {
                return Err(invalid(
                    "upper",
                    s.upper,
                    "a finite frequency above the lower one, rad/s",
                ));
            }
            if !(s.jitter.is_finite() && (0.0..1.0).contains(&s.jitter)) {
                return Err(invalid("jitter", s.jitter, "a share of dw in [0, 1)"));
            }
        }
        if self.psd.samples > 0 && (self.psd.segment < 16 || !self.psd.segment.is_power_of_two()) {
            return Err(invalid(
                "psd.segment",
                self.psd.segment as f64,
                "a power of two >= 16 steps",
            ));
        }
        if self.threads > 1024 {
            return Err(invalid(
                "threads",
                self.threads as f64,
                "at most 1024 threads",
            ));
        }
        Ok(())
    }
}
