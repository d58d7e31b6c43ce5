//! The road generators (docs/model.md sections 4 and 10): each produces the road height h
//! of `L` samples side by side at every half step `Delta = dt / 2`, i.e. at every stage of
//! RK4, with no discretization error of its own.
//!
//! - `exact`: the Ornstein-Uhlenbeck process `h' + aV h = W` sampled exactly,
//!   `h(t + Delta) = rho h(t) + sigma sqrt(1 - rho^2) xi`, `rho = exp(-aV Delta)`.
//! - `fft`: the spectral representation (Shinozuka & Deodatis 1991)
//!   `h_j = sum_k sqrt(2) A_k cos(w_k j Delta + phi_k)` with `w_k = k dw`,
//!   `dw = 2 pi / (M Delta)` and `M` above the number of half steps (twice `2^k` or `3 2^k`, the
//!   smallest; [`Plan::length_at_least`]), so that
//!   no period falls inside the simulated time. The amplitudes `A_k^2 = 2 S(w_k) dw` use the
//!   PSD of the road *sampled* every `Delta`, the folded (aliased) S_h
//!   `S(w) = sigma^2 Delta / (2 pi) sinh(aV Delta) / (cosh(aV Delta) - cos(w Delta))`,
//!   whose integral over the band is sigma^2: the samples have the statistics of the exact
//!   process at the stages. Each random phase takes one word of the sample's stream (k in
//!   order), its cosine and sine come from polynomials of IEEE operations only (`turn`, no
//!   libm), vectorized over the lanes; the real sequence comes from one complex FFT of half its
//!   length (the even and odd points as real and imaginary parts).
//! - `shinozuka`: the paper's harmonic superposition of the white noise W (section 10,
//!   N harmonics, jitter, random phases), passed exactly through the road filter: each
//!   harmonic `sqrt(2) a cos(w'_k t + phi_k)` of W gives the harmonic
//!   `b_k cos(w'_k t + theta_k)` of h, `b_k = sqrt(2) a / |i w'_k + aV|`,
//!   `theta_k = phi_k - atan2(w'_k, aV)`. Each harmonic is advanced by the recurrence
//!   `x(j + 1) = 2 cos(w'_k Delta) x(j) - x(j - 1)` (exact in exact arithmetic) and reset
//!   from its closed form every [`RESYNC`] half steps, which bounds the rounding error;
//!   16 half steps at a time so that each harmonic's state is loaded once per block.

use ridelab_model::Road;

use crate::fft::Plan;
use crate::normal::{unit, Ziggurat};
use crate::settings::{Generator, Shinozuka};
use crate::streams::Streams;

/// Half steps produced at a time.
pub const BLOCK: usize = 16;

/// The harmonics of `shinozuka` are recomputed from their closed form every this many half
/// steps (a multiple of [`BLOCK`]). Between resets the recurrence's rounding error grows
/// like `sqrt(j) eps / sin(w Delta)`: below 1e-11 of the lowest harmonic at the paper's
/// settings.
pub const RESYNC: u64 = 4096;

/// What every block of samples shares: constants and tables of the generator.
#[derive(Debug)]
pub(crate) enum Shared {
    Exact {
        sigma: f64,
        rho: f64,
        innovation: f64,
    },
    Fft {
        /// M, the number of road points of one period.
        points: usize,
        /// The inverse transform of length M / 2.
        plan: Plan,
        /// `A_k`, `k < M / 2`.
        amplitude: Vec<f64>,
        /// `exp(i 2 pi k / M)`, `k < M / 2`.
        rotation: Vec<(f64, f64)>,
    },
    Shinozuka {
        settings: Shinozuka,
        /// `sqrt(2 S_w dw)`.
        amplitude: f64,
        dw: f64,
        pole: f64,
    },
}

impl Shared {
    /// `half_steps` is the number of half steps after t = 0 that will be asked for.
    pub fn new(generator: &Generator, road: &Road, dt: f64, half_steps: u64) -> Self {
        let delta = dt / 2.0;
        let pole = road.pole();
        let sigma = road.variance.sqrt();
        match generator {
            Generator::Exact => {
                let rho = (-pole * delta).exp();
                let innovation = sigma * (-(-2.0 * pole * delta).exp_m1()).sqrt();
                Self::Exact {
                    sigma,
                    rho,
                    innovation,
                }
            }
            Generator::Fft => {
                // M / 2 is the transform's length: 2^k or 3 2^k, the smallest that covers
                // the half steps (within a factor 4/3 instead of 2).
                let points =
                    2 * Plan::length_at_least(((half_steps + 1) as usize).div_ceil(2)).max(8);
                let dw = 2.0 * std::f64::consts::PI / (points as f64 * delta);
                let a = pole * delta;
                let folded = |w: f64| {
                    road.variance * delta / (2.0 * std::f64::consts::PI) * a.sinh()
                        / (a.cosh() - (w * delta).cos())
                };
                let amplitude = (0..points / 2)
                    .map(|k| {
                        let weight = if k == 0 { 1.0 } else { 2.0 };
                        (weight * folded(k as f64 * dw) * dw).sqrt()
                    })
                    .collect();
                let rotation = (0..points / 2)
                    .map(|k| {
                        let angle = 2.0 * std::f64::consts::PI * k as f64 / points as f64;
                        (angle.cos(), angle.sin())
                    })
                    .collect();
                Self::Fft {
                    points,
                    plan: Plan::new(points / 2, true),
                    amplitude,
                    rotation,
                }
            }
            Generator::Shinozuka(s) => {
                let dw = (s.upper - s.lower) / s.harmonics as f64;
                let s_w = road.variance * pole / std::f64::consts::PI;
                Self::Shinozuka {
                    settings: *s,
                    amplitude: (2.0 * s_w * dw).sqrt(),
                    dw,
                    pole,
                }
            }
        }
    }

    /// The variance of the generated road: sigma^2 for `exact` and `fft`, the band-limited
    /// `(2/pi) (atan(w_u/aV) - atan(w_l/aV)) sigma^2` for `shinozuka`.
    pub fn variance(generator: &Generator, road: &Road) -> f64 {
        match generator {
            Generator::Shinozuka(s) => {
                let av = road.pole();
                2.0 / std::f64::consts::PI
                    * ((s.upper / av).atan() - (s.lower / av).atan())
                    * road.variance
            }
            _ => road.variance,
        }
    }
}

/// Buffers of lanes kept between the blocks a thread runs. The `fft` road takes four
/// of half a megabyte or more a block (at the paper's duration); allocated afresh, each
/// was mapped, faulted in page by page and unmapped again every block, and the kernel's
/// page faults took a quarter of an `fft` run's time.
#[derive(Default)]
pub(crate) struct Pool(Vec<Box<dyn std::any::Any + Send>>);

impl Pool {
    /// A buffer of `len` elements, its memory kept from an earlier use where it can be:
    /// what they hold is unspecified (zeros or an earlier block's values), so the caller
    /// writes every element it reads; `len` 0 for a buffer to push into.
    pub(crate) fn take<const L: usize>(&mut self, len: usize) -> Vec<[f64; L]> {
        let found = self.0.iter().position(|b| b.is::<Vec<[f64; L]>>());
        let mut v = match found.map(|i| self.0.swap_remove(i).downcast::<Vec<[f64; L]>>()) {
            Some(Ok(v)) => *v,
            _ => Vec::new(),
        };
        v.truncate(len);
        v.resize(len, [0.0; L]);
        v
    }

    /// Keeps `v` for a later [`Self::take`].
    pub(crate) fn give<const L: usize>(&mut self, v: Vec<[f64; L]>) {
        self.0.push(Box::new(v));
    }
}

/// The pools of one run. Each rayon job leases one for its blocks and hands it back when it
/// ends, so that the run faults its buffers in about once per thread however many jobs
/// rayon splits it into, and frees them all when it ends.
#[derive(Default)]
pub(crate) struct Pools(std::sync::Mutex<Vec<Pool>>);

impl Pools {
    pub(crate) fn lease(&self) -> Lease<'_> {
        let pool = self
            .0
            .lock()
            .ok()
            .and_then(|mut free| free.pop())
            .unwrap_or_default();
        Lease { pool, home: self }
    }
}

/// A [`Pool`] of [`Pools`], handed back when dropped.
pub(crate) struct Lease<'a> {
    pub(crate) pool: Pool,
    home: &'a Pools,
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        // A poisoned lock (a panicking job) only loses the pool.
        if let Ok(mut free) = self.home.0.lock() {
            free.push(std::mem::take(&mut self.pool));
        }
    }
}

/// The generator's state for one block of `L` samples.
pub(crate) enum Lanes<const L: usize> {
    Exact {
        h: [f64; L],
    },
    Fft {
        re: Vec<[f64; L]>,
        im: Vec<[f64; L]>,
        /// The half step of the next value.
        next: usize,
    },
    Shinozuka {
        /// `2 cos(w'_k Delta)`, the value at the last produced half step and at the one
        /// before, and the closed form's amplitude, frequency and phase.
        c: Vec<[f64; L]>,
        x: Vec<[f64; L]>,
        previous: Vec<[f64; L]>,
        b: Vec<[f64; L]>,
        w: Vec<[f64; L]>,
        theta: Vec<[f64; L]>,
        /// The last produced half step.
        index: u64,
        delta: f64,
    },
}

/// `(cos 2 pi u, sin 2 pi u)` for `u = unit(word)` in [0, 1), from IEEE additions,
/// multiplications and fused multiply-adds alone (`mul_add`, correctly rounded; no libm
/// transcendental), so that every lane and code path gives the same bits: `4u` is
/// split into the nearest quarter turn `q` and a remainder `r` in [-1/2, 1/2] (both exact,
/// by the 1.5 * 2^52 rounding trick), the angle `a = r pi / 2` (|a| <= pi/4) has its sine
/// and cosine from their Taylor series to degree 17 and 18 (truncation below 1e-19), and the
/// quarter turns swap and negate them. Accurate to a few ulp.
/// The quarter turns are applied with bit masks, not branches, so that a loop of turns
/// vectorizes.
#[inline(always)]
fn turn(word: u64) -> (f64, f64) {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // sin a = a + a z S(z), cos a = 1 - z (1/2 - z C(z)): the coefficients +-1/k! from
    // degree 17 and 18 down.
    const S: [f64; 8] = [
        1.0 / 355_687_428_096_000.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 39_916_800.0,
        1.0 / 362_880.0,
        -1.0 / 5_040.0,
        1.0 / 120.0,
        -1.0 / 6.0,
    ];
    const C: [f64; 8] = [
        -1.0 / 6_402_373_705_728_000.0,
        1.0 / 20_922_789_888_000.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 479_001_600.0,
        -1.0 / 3_628_800.0,
        1.0 / 40_320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
    ];
    let t = 4.0 * unit(word);
    let rounded = t + ROUND;
    let q = rounded.to_bits() & 3;
    let a = (t - (rounded - ROUND)) * std::f64::consts::FRAC_PI_2;
    let z = a * a;
    let mut ps = S[0];
    let mut pc = C[0];
    // Horner's steps fused (`mul_add`, correctly rounded: the same bits on every path).
    for k in 1..8 {
        ps = ps.mul_add(z, S[k]);
        pc = pc.mul_add(z, C[k]);
    }
    let s = (a + a * (z * ps)).to_bits();
    let c = (1.0 - z * (0.5 - z * pc)).to_bits();
    // Odd quarter turns swap cosine and sine; turns 1 and 2 negate the cosine, 2 and 3 the
    // sine.
    let swap = 0u64.wrapping_sub(q & 1);
    let x = (c & !swap) | (s & swap);
    let y = (s & !swap) | (c & swap);
    let cos = f64::from_bits(x ^ (((q ^ (q >> 1)) & 1) << 63));
    let sin = f64::from_bits(y ^ ((q >> 1) << 63));
    (cos, sin)
}

impl<const L: usize> Lanes<L> {
    /// Draws each lane's randomness from its stream and returns the state with the road
    /// height at t = 0.
    #[inline(always)]
    pub fn new(
        shared: &Shared,
        streams: &mut Streams<L>,
        dt: f64,
        pool: &mut Pool,
    ) -> (Self, [f64; L]) {
        match shared {
            Shared::Exact { sigma, .. } => {
                let xi = Ziggurat::get().sample_lanes(streams);
                let h = xi.map(|x| sigma * x);
                (Self::Exact { h }, h)
            }
            Shared::Fft {
                points,
                plan,
                amplitude,
                rotation,
            } => {
                let half = points / 2;
                // X_k = A_k / sqrt(2) e^(i phi_k) for k >= 1, X_0 = sqrt(2) A_0 cos(phi_0).
                // Filled in order below, not zeroed first (2 MB a block of 8 at the paper's
                // settings).
                let (mut xr, mut xi) = (pool.take::<L>(0), pool.take::<L>(0));
                let scale: Vec<f64> = amplitude
                    .iter()
                    .enumerate()
                    .map(|(k, a)| {
                        if k == 0 {
                            std::f64::consts::SQRT_2 * a
                        } else {
                            a * std::f64::consts::FRAC_1_SQRT_2
                        }
                    })
                    .collect();
                // One word of every lane's stream for each phase, k in order, a row of words
                // at a time; the turns of all lanes' words in one loop over the flattened
                // rows, which the compiler vectorizes.
                const ROWS: usize = 32;
                let mut words = [[0u64; L]; ROWS];
                let (mut c, mut s) = ([[0.0; L]; ROWS], [[0.0; L]; ROWS]);
                for k0 in (0..half).step_by(ROWS) {
                    let rows = ROWS.min(half - k0);
                    for w in words.iter_mut().take(rows) {
                        *w = streams.take();
                    }
                    for ((w, c), s) in words.as_flattened()[..rows * L]
                        .iter()
                        .zip(c.as_flattened_mut())
                        .zip(s.as_flattened_mut())
                    {
                        (*c, *s) = turn(*w);
                    }
                    for (i, k) in (k0..k0 + rows).enumerate() {
                        xr.push(std::array::from_fn(|l| scale[k] * c[i][l]));
                        xi.push(std::array::from_fn(|l| scale[k] * s[i][l]));
                    }
                }
                // X_0 is real.
                xi[0] = [0.0; L];
                // Y_k = E_k + i O_k, E_k = X_k + conj X_(M/2-k), O_k = (X_k - conj
                // X_(M/2-k)) e^(i 2 pi k / M), with X_(M/2) = 0; by pairs (k, M/2 - k) for
                // 0 < k < M/4, the ends apart so that the middle runs without branches, each
                // written where the transform takes it (`Plan::position`: no permutation
                // pass, and the transform runs in place).
                let pack = |xr: f64, xi: f64, cr: f64, ci: f64, (wr, wi): (f64, f64)| {
                    let (er, ei) = (xr + cr, xi - ci);
                    let (dr, di) = (xr - cr, xi + ci);
                    let (or, oi) = (dr * wr - di * wi, dr * wi + di * wr);
                    (er - oi, ei + or)
                };
                // Every place is written below (the positions are a permutation), so a
                // buffer kept from an earlier block is not zeroed first.
                let (mut re, mut im) = (pool.take::<L>(half), pool.take::<L>(half));
                let (p0, pm) = (plan.position(0), plan.position(half / 2));
                let m = half / 2;
                for l in 0..L {
                    let y0 = pack(xr[0][l], xi[0][l], 0.0, 0.0, rotation[0]);
                    re[p0][l] = y0.0;
                    im[p0][l] = y0.1;
                    let ym = pack(xr[m][l], xi[m][l], xr[m][l], xi[m][l], rotation[m]);
                    re[pm][l] = ym.0;
                    im[pm][l] = ym.1;
                }
                for k in 1..m {
                    let j = half - k;
                    let (wk, wj) = (rotation[k], rotation[j]);
                    let (xkr, xki, cr, ci) = (xr[k], xi[k], xr[j], xi[j]);
                    let (mut ykr, mut yki, mut yjr, mut yji) =
                        ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
                    for l in 0..L {
                        (ykr[l], yki[l]) = pack(xkr[l], xki[l], cr[l], ci[l], wk);
                        (yjr[l], yji[l]) = pack(cr[l], ci[l], xkr[l], xki[l], wj);
                    }
                    let (pk, pj) = (plan.position(k), plan.position(j));
                    (re[pk], im[pk], re[pj], im[pj]) = (ykr, yki, yjr, yji);
                }
                pool.give(xr);
                pool.give(xi);
                plan.transform_placed(&mut re, &mut im);
                let h0 = re[0];
                (Self::Fft { re, im, next: 1 }, h0)
            }
            Shared::Shinozuka {
                settings,
                amplitude,
                dw,
                pole,
            } => {
                let n = settings.harmonics;
                let delta = dt / 2.0;
                let mut c = vec![[0.0; L]; n];
                let mut x = vec![[0.0; L]; n];
                let mut previous = vec![[0.0; L]; n];
                let mut b = vec![[0.0; L]; n];
                let mut w = vec![[0.0; L]; n];
                let mut theta = vec![[0.0; L]; n];
                let mut h0 = [0.0; L];
                // The phases, then the jitters (k >= 2, 1-based), one word of every lane's
                // stream for each, in that order.
                for t in theta.iter_mut() {
                    let words = streams.take();
                    for l in 0..L {
                        t[l] = 2.0 * std::f64::consts::PI * unit(words[l]);
                    }
                }
                let width = settings.jitter * dw;
                for (k, wk) in w.iter_mut().enumerate() {
                    let centre = settings.lower + (k as f64 + 0.5) * dw;
                    // The first harmonic keeps w_1.
                    let words = if k == 0 { None } else { Some(streams.take()) };
                    for l in 0..L {
                        let jitter = match words {
                            None => 0.0,
                            Some(words) => (unit(words[l]) - 0.5) * width,
                        };
                        wk[l] = centre + jitter;
                    }
                }
                for l in 0..L {
                    for k in 0..n {
                        let wk = w[k][l];
                        b[k][l] = std::f64::consts::SQRT_2 * amplitude / wk.hypot(*pole);
                        theta[k][l] -= wk.atan2(*pole);
                        c[k][l] = 2.0 * (wk * delta).cos();
                        x[k][l] = b[k][l] * theta[k][l].cos();
                        previous[k][l] = b[k][l] * (theta[k][l] - wk * delta).cos();
                        h0[l] += x[k][l];
                    }
                }
                (
                    Self::Shinozuka {
                        c,
                        x,
                        previous,
                        b,
                        w,
                        theta,
                        index: 0,
                        delta,
                    },
                    h0,
                )
            }
        }
    }

    /// Returns the buffers worth keeping to the pool.
    pub fn recycle(self, pool: &mut Pool) {
        if let Self::Fft { re, im, .. } = self {
            pool.give(re);
            pool.give(im);
        }
    }

    /// The next `out.len()` (at most [`BLOCK`]) half steps' road heights.
    #[inline(always)]
    pub fn fill(&mut self, shared: &Shared, streams: &mut Streams<L>, out: &mut [[f64; L]]) {
        debug_assert!(out.len() <= BLOCK);
        match (self, shared) {
            (
                Self::Exact { h },
                Shared::Exact {
                    rho, innovation, ..
                },
            ) => {
                let mut xi = [[0.0; L]; BLOCK];
                let xi = &mut xi[..out.len()];
                Ziggurat::get().fill_lanes(streams, xi);
                for (o, xi) in out.iter_mut().zip(xi.iter()) {
                    for l in 0..L {
                        h[l] = h[l].mul_add(*rho, *innovation * xi[l]);
                    }
                    *o = *h;
                }
            }
            (Self::Fft { re, im, next }, Shared::Fft { .. }) => {
                for o in out.iter_mut() {
                    let i = *next / 2;
                    *o = if *next % 2 == 0 { re[i] } else { im[i] };
                    *next += 1;
                }
            }
            (
                Self::Shinozuka {
                    c,
                    x,
                    previous,
                    b,
                    w,
                    theta,
                    index,
                    delta,
                },
                Shared::Shinozuka { .. },
            ) => {
                // Two harmonics at a time, so that each half step's sum is loaded and stored
                // once for both (its 16 x L values do not fit in registers). Each step of the
                // recurrence is one fused multiply-add: the same bits on every code path
                // (`mul_add` is correctly rounded; FMA3 makes it one instruction).
                let mut acc = [[0.0; L]; BLOCK];
                let pairs = c.len() / 2;
                for k in (0..pairs).map(|k| 2 * k) {
                    let (c1, c2) = (c[k], c[k + 1]);
                    let (mut x1, mut x2) = (x[k], x[k + 1]);
                    let (mut p1, mut p2) = (previous[k], previous[k + 1]);
                    for a in acc.iter_mut() {
                        let mut n1 = [0.0; L];
                        let mut n2 = [0.0; L];
                        for l in 0..L {
                            n1[l] = c1[l].mul_add(x1[l], -p1[l]);
                            n2[l] = c2[l].mul_add(x2[l], -p2[l]);
                            a[l] += n1[l] + n2[l];
                        }
                        (p1, x1) = (x1, n1);
                        (p2, x2) = (x2, n2);
                    }
                    (x[k], x[k + 1]) = (x1, x2);
                    (previous[k], previous[k + 1]) = (p1, p2);
                }
                for k in 2 * pairs..c.len() {
                    let ck = c[k];
                    let mut xk = x[k];
                    let mut pk = previous[k];
                    for a in acc.iter_mut() {
                        let mut next = [0.0; L];
                        for l in 0..L {
                            next[l] = ck[l].mul_add(xk[l], -pk[l]);
                            a[l] += next[l];
                        }
                        pk = xk;
                        xk = next;
                    }
                    x[k] = xk;
                    previous[k] = pk;
                }
                out.copy_from_slice(&acc[..out.len()]);
                *index += BLOCK as u64;
                if *index % RESYNC == 0 {
                    let t = *index as f64 * *delta;
                    for k in 0..c.len() {
                        for l in 0..L {
                            let wk = w[k][l];
                            x[k][l] = b[k][l] * (wk * t + theta[k][l]).cos();
                            previous[k][l] = b[k][l] * (wk * (t - *delta) + theta[k][l]).cos();
                        }
                    }
                }
            }
            _ => unreachable!("generator state and shared tables of different kinds"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pool_hands_back_a_buffer_of_the_same_lanes_and_the_length_asked() {
        let mut pool = Pool::default();
        let mut four: Vec<[f64; 4]> = pool.take(3);
        assert_eq!(four, vec![[0.0; 4]; 3]);
        four.resize(100, [1.0; 4]);
        let memory = four.as_ptr();
        pool.give(four);
        pool.give(vec![[2.0; 8]; 7]);
        let eight: Vec<[f64; 8]> = pool.take(9);
        assert_eq!(eight.len(), 9);
        let four: Vec<[f64; 4]> = pool.take(50);
        assert!(four.len() == 50 && four.as_ptr() == memory);
        let fresh: Vec<[f64; 4]> = pool.take(0);
        assert!(fresh.is_empty());
    }

    #[test]
    fn a_turn_is_libms_cosine_and_sine_of_two_pi_u_to_rounding() {
        let mut worst = 0.0f64;
        for i in 0..200_000u64 {
            // Every quarter turn's ends and the points between.
            let even = ((i as f64 / 200_000.0) * (1u64 << 53) as f64) as u64;
            for word in [i.wrapping_mul(0x9e37_79b9_7f4a_7c15), even << 11] {
                let (c, s) = turn(word);
                let u = unit(word);
                let angle = 2.0 * std::f64::consts::PI * u;
                worst = worst
                    .max((c - angle.cos()).abs())
                    .max((s - angle.sin()).abs())
                    .max((c * c + s * s - 1.0).abs());
            }
        }
        // The angle 2 pi u itself is rounded to 4.4e-16 x 2 pi; the series to below 1e-19.
        assert!(worst < 3e-15, "largest difference {worst:e}");
        assert_eq!(turn(0), (1.0, 0.0));
        let quarter = turn(1 << 62);
        assert!(quarter.0.abs() < 1e-16 && quarter.1 == 1.0);
    }
}
