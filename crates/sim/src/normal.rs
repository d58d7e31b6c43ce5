//! Standard normal deviates from raw 64-bit words: the Ziggurat method of Marsaglia & Tsang
//! (2000) with 256 layers, in floating point.
//!
//! Portable: the layers are computed once with `exp`, `ln` and `sqrt`, the fast path (about
//! 99% of draws) is a multiplication and a comparison, and the wedges and the tail call
//! `exp` and `ln` of the platform's libm, which is deterministic on a given platform. Each
//! draw consumes whole words of the sample's own streams, so a sample's numbers do not
//! depend on other samples, lanes or threads: in lanes (`Ziggurat::sample_lanes`) one word
//! of its main stream, and the slow path's further words from its side stream.
//!
//! ## Reference
//!
//! Marsaglia, G. & Tsang, W. W. (2000), "The Ziggurat method for generating random
//! variables", *Journal of Statistical Software* 5(8).

use std::sync::OnceLock;

use rand_core::Rng;

use crate::road::BLOCK;
use crate::streams::Streams;

const LAYERS: usize = 256;
/// The start of the tail, r.
const R: f64 = 3.654_152_885_361_009;
/// The area of each layer, v.
const V: f64 = 0.004_928_673_233_99;

struct Tables {
    /// Right edges of the layers, x[0] = v / f(r) (the base's virtual width) ... x[256] = 0.
    x: [f64; LAYERS + 1],
    /// f(x[i]) = exp(-x[i]^2 / 2).
    f: [f64; LAYERS + 1],
    /// The fast path's test in integers: for the 53-bit `n = bits >> 11` of a word in layer
    /// i, `unit(bits) * x[i] < x[i + 1]` exactly when `n < threshold[i]` (the product is
    /// monotonic in n; the threshold is found by bisection on that very product).
    threshold: [u64; LAYERS],
    /// `+-x[i] 2^-53` by the layer and sign bits (`bits & 0x1ff`): `n * signed[j]` is the
    /// fast path's deviate, bit for bit (the scaling by 2^-53 is exact and rounding is
    /// symmetric, so one rounded product gives what `unit`, `* x[i]` and the sign do).
    signed: [f64; 2 * LAYERS],
}

/// 2^-53, the weight of the last bit of [`unit`].
const ULP53: f64 = 1.0 / (1u64 << 53) as f64;

/// The smallest 53-bit n whose deviate `n 2^-53 x` is not below `edge` (2^53 if none).
fn threshold(x: f64, edge: f64) -> u64 {
    let inside = |n: u64| (n as f64 * ULP53) * x < edge;
    let (mut lo, mut hi) = (0u64, 1u64 << 53);
    if !inside(0) {
        return 0;
    }
    // inside(lo), and hi is outside or past the end.
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if inside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let pdf = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; LAYERS + 1];
        x[0] = V / pdf(R);
        x[1] = R;
        for i in 1..LAYERS - 1 {
            x[i + 1] = (-2.0 * (pdf(x[i]) + V / x[i]).ln()).sqrt();
        }
        x[LAYERS] = 0.0;
        let mut f = [0.0; LAYERS + 1];
        for i in 0..=LAYERS {
            f[i] = pdf(x[i]);
        }
        let threshold = std::array::from_fn(|i| threshold(x[i], x[i + 1]));
        let signed = std::array::from_fn(|j| {
            let v = x[j % LAYERS] * ULP53;
            if j >= LAYERS {
                -v
            } else {
                v
            }
        });
        Tables {
            x,
            f,
            threshold,
            signed,
        }
    })
}

/// A uniform number in [0, 1) from the top 53 bits of a word.
#[inline(always)]
pub fn unit(bits: u64) -> f64 {
    exact_f64(bits >> 11) * (1.0 / (1u64 << 53) as f64)
}

/// `n as f64` for `n < 2^53` (exact), in operations every SIMD level has: the low 52 bits
/// as the mantissa of 2^52 less 2^52, plus 2^52 if bit 52 is set. Without AVX-512DQ there
/// is no vector conversion of 64-bit integers, and `as f64` would leave the lanes scalar.
#[inline(always)]
fn exact_f64(n: u64) -> f64 {
    const TWO52: u64 = 0x4330_0000_0000_0000;
    let low = f64::from_bits(TWO52 | (n & ((1 << 52) - 1))) - f64::from_bits(TWO52);
    low + f64::from_bits((n >> 52).wrapping_neg() & TWO52)
}

/// A uniform number in (0, 1].
#[inline]
fn unit_open(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// One standard normal deviate.
#[inline]
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    Ziggurat::get().sample(rng)
}

/// The tables of the method, fetched once per block of work.
pub struct Ziggurat(&'static Tables);

impl Ziggurat {
    pub fn get() -> Self {
        Self(tables())
    }

    /// One standard normal deviate: the fast path inline, the rare rest out of line.
    #[inline(always)]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let bits = rng.next_u64();
        fast(self.0, bits).unwrap_or_else(|| slow(self.0, rng, bits))
    }

    /// One standard normal deviate in every lane, each from its own stream: one word of
    /// every lane's stream, and for a lane outside its layer (about 1% of draws) the scalar
    /// slow path of [`Self::sample`] with its further words from the lane's side stream, so
    /// that the lanes stay in step.
    #[inline(always)]
    pub(crate) fn sample_lanes<const L: usize>(&self, streams: &mut Streams<L>) -> [f64; L] {
        let t = self.0;
        let bits = streams.take();
        let inside = bits.map(|b| fast(t, b));
        std::array::from_fn(|l| inside[l].unwrap_or_else(|| slow(t, &mut streams.side(l), bits[l])))
    }
}

/// The fast path of every draw (about 99% of words): the deviate of a word inside its
/// layer, by the integer test and the one product of [`Tables`].
#[inline(always)]
fn fast(t: &Tables, bits: u64) -> Option<f64> {
    let n = bits >> 11;
    // `n as f64` is `unit`'s exact conversion (a scalar instruction).
    (n < t.threshold[(bits & 0xff) as usize]).then(|| n as f64 * t.signed[(bits & 0x1ff) as usize])
}

impl Ziggurat {
    /// `out.len()` (at most [`BLOCK`]) draws of [`Self::sample_lanes`] in a row, the same numbers:
    /// the words of every draw first (the generators' vector steps), then the deviates one
    /// lane and draw at a time in scalar code. The Ziggurat's table lookups are per lane in
    /// any case, and a scalar loop keeps them off the vector registers: no moves between
    /// the two, no shuffles.
    #[inline(always)]
    pub(crate) fn fill_lanes<const L: usize>(
        &self,
        streams: &mut Streams<L>,
        out: &mut [[f64; L]],
    ) {
        let t = self.0;
        let mut words = [[0u64; L]; BLOCK];
        let words = &mut words[..out.len()];
        for w in words.iter_mut() {
            *w = streams.take();
        }
        for (o, w) in out.iter_mut().zip(words.iter()) {
            for l in 0..L {
                let bits = w[l];
                o[l] = fast(t, bits).unwrap_or_else(|| slow(t, &mut streams.side(l), bits));
            }
        }
    }
}

#[inline(never)]
fn slow<R: Rng + ?Sized>(t: &Tables, rng: &mut R, first: u64) -> f64 {
    let mut first = Some(first);
    loop {
        let bits = first.take().unwrap_or_else(|| rng.next_u64());
        let i = (bits & 0xff) as usize;
        let negative = bits & 0x100 != 0;
        let x = unit(bits) * t.x[i];
        let sign = |v: f64| if negative { -v } else { v };
        if x < t.x[i + 1] {
            return sign(x);
        }
        if i == 0 {
            // The tail beyond r (Marsaglia 1964).
            loop {
                let a = -unit_open(rng.next_u64()).ln() / R;
                let b = -unit_open(rng.next_u64()).ln();
                if 2.0 * b >= a * a {
                    return sign(R + a);
                }
            }
        }
        let y = t.f[i + 1] + unit(rng.next_u64()) * (t.f[i] - t.f[i + 1]);
        if y < (-0.5 * x * x).exp() {
            return sign(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::SIDE;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{SeedableRng, TryRng};
    use std::convert::Infallible;

    /// A generator that hands out the words of an iterator.
    struct FromWords<'a, I: Iterator<Item = u64>>(&'a mut I);

    impl<I: Iterator<Item = u64>> TryRng for FromWords<'_, I> {
        type Error = Infallible;
        fn try_next_u32(&mut self) -> Result<u32, Infallible> {
            Ok(self.0.next().expect("words") as u32)
        }
        fn try_next_u64(&mut self) -> Result<u64, Infallible> {
            Ok(self.0.next().expect("words"))
        }
        fn try_fill_bytes(&mut self, _: &mut [u8]) -> Result<(), Infallible> {
            unreachable!("the Ziggurat reads words")
        }
    }

    #[test]
    fn the_conversion_is_as_f64_and_the_lanes_draw_what_the_scalar_draw_does() {
        for n in [
            0,
            1,
            2,
            (1 << 52) - 1,
            1 << 52,
            (1 << 52) + 1,
            (1 << 53) - 1,
        ] {
            assert_eq!(exact_f64(n).to_bits(), (n as f64).to_bits(), "{n}");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let n = rng.next_u64() >> 11;
            assert_eq!(exact_f64(n).to_bits(), (n as f64).to_bits(), "{n}");
        }
        let z = Ziggurat::get();
        let mut streams = Streams::<5>::new(9, 100);
        let stream = |s: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(9);
            r.set_stream(s);
            r
        };
        let mut main: Vec<_> = (0..5)
            .map(|l| crate::streams::tests::reference(9, 100 + l))
            .collect();
        let mut side: Vec<ChaCha8Rng> = (0..5).map(|l| stream(SIDE + 100 + l)).collect();
        let mut slow_words = 0;
        for _ in 0..20_000 {
            let x = z.sample_lanes(&mut streams);
            for l in 0..5 {
                // The scalar draw on the lane's word, then on its side stream.
                let first = rand_xoshiro::rand_core::RngCore::next_u64(&mut main[l]);
                let mut words = std::iter::once(first).chain(std::iter::from_fn(|| {
                    slow_words += 1;
                    Some(side[l].next_u64())
                }));
                let mut rng = FromWords(&mut words);
                assert_eq!(x[l].to_bits(), z.sample(&mut rng).to_bits());
            }
        }
        assert!(slow_words > 100, "{slow_words} words from the side streams");
    }

    #[test]
    fn the_integer_thresholds_decide_as_the_floating_point_test() {
        let t = tables();
        for i in 0..LAYERS {
            let k = t.threshold[i];
            let deviate = |n: u64| unit(n << 11) * t.x[i];
            if k > 0 {
                assert!(deviate(k - 1) < t.x[i + 1], "layer {i}: {k} - 1 is outside");
            }
            if k < 1 << 53 {
                assert!(deviate(k) >= t.x[i + 1], "layer {i}: {k} is inside");
            }
            // Every layer but the last (whose inner edge is 0) accepts most of its words.
            if i < LAYERS - 1 {
                assert!(k > 1 << 52, "layer {i}: threshold {k}");
            }
            for n in [0, 1, k.saturating_sub(1), (1 << 53) - 1] {
                for sign in [0, LAYERS] {
                    let v = deviate(n);
                    let v = if sign > 0 { -v } else { v };
                    let got = n as f64 * t.signed[i + sign];
                    assert_eq!(got.to_bits(), v.to_bits(), "layer {i}, n {n}, sign {sign}");
                }
            }
        }
        assert_eq!(t.threshold[LAYERS - 1], 0, "the top layer has no inside");
    }

    #[test]
    fn a_filled_block_is_the_draws_in_a_row() {
        let z = Ziggurat::get();
        let (mut a, mut b) = (Streams::<5>::new(4, 30), Streams::<5>::new(4, 30));
        for len in [16, 1, 7, 16, 16, 3] {
            let mut block = [[0.0; 5]; 16];
            z.fill_lanes(&mut a, &mut block[..len]);
            for row in &block[..len] {
                let want = z.sample_lanes(&mut b);
                assert_eq!(row.map(f64::to_bits), want.map(f64::to_bits));
            }
        }
    }

    #[test]
    fn the_layers_close_at_zero_and_the_draws_have_normal_moments_and_quantiles() {
        let t = tables();
        // The recursion must end near the top of the density: x[255] small, f[255] near 1.
        assert!(
            t.x[LAYERS - 1] > 0.0 && t.x[LAYERS - 1] < 0.3,
            "{}",
            t.x[255]
        );
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 400_000;
        let draws: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = draws.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / var.powi(2);
        // Standard errors: 1/sqrt(n) = 1.6e-3, sqrt(2/n) = 2.2e-3, sqrt(24/n) = 7.7e-3.
        assert!(mean.abs() < 5.0 * 1.6e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 2.2e-3, "variance {var}");
        assert!((kurt - 3.0).abs() < 5.0 * 7.7e-3, "kurtosis {kurt}");
        // Tail and centre shares against the normal distribution function.
        for (level, share) in [
            (0.5, 0.617_075),
            (1.0, 0.317_311),
            (2.0, 0.045_500),
            (3.0, 0.002_700),
            (3.8, 1.447e-4),
        ] {
            let got = draws.iter().filter(|x| x.abs() > level).count() as f64 / n as f64;
            let se = (share * (1.0 - share) / n as f64).sqrt();
            assert!(
                (got - share).abs() < 5.0 * se,
                "P(|x| > {level}) = {got}, expected {share}"
            );
        }
    }
}
