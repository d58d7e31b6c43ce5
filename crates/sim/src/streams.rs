//! The random words of `L` samples side by side. Sample i reads its own xoshiro256++
//! generator (Blackman & Vigna), one 64-bit word per draw with all lanes in step, its state
//! seeded with the first four words of ChaCha8 stream i (that of `rand_chacha`'s
//! `ChaCha8Rng` seeded with the seed, `set_stream(i)`): the generator of
//! `rand_xoshiro::Xoshiro256PlusPlus::from_seed` on those 32 bytes. A draw advances every
//! lane's state in one loop over the lanes (additions, shifts and exclusive-ors on 64-bit
//! integers, which every SIMD level has), so that it costs a few vector instructions for all
//! lanes; ChaCha8 would cost about six times as many, and the draws were 45% of a step. The
//! seeds are 256-bit words of a cryptographic stream, so two samples' sequences (period
//! 2^256 - 1) overlap with negligible probability. The rare draw that needs more than one
//! word (the Ziggurat's wedges and tail) takes the others from the sample's side stream,
//! ChaCha8 stream `2^63 + i` ([`SIDE`]), so that the lanes never fall out of step.
//!
//! ## References
//!
//! - Bernstein, D. J. (2008), "ChaCha, a variant of Salsa20" (8 rounds here).
//! - Blackman, D. & Vigna, S. (2021), "Scrambled linear pseudorandom number generators",
//!   *ACM Transactions on Mathematical Software* 47(4).

use std::convert::Infallible;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng, TryRng};

/// The side stream of sample i is stream `SIDE + i`.
pub const SIDE: u64 = 1 << 63;

/// 64-bit words of one ChaCha block.
const BLOCK_WORDS: usize = 8;

const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// The streams of samples `first .. first + L`.
pub(crate) struct Streams<const L: usize> {
    seed: [u8; 32],
    stream: [u64; L],
    /// `state[j][l]`: word j of lane l's xoshiro256++ state.
    state: [[u64; L]; 4],
    side: [Option<ChaCha8Rng>; L],
    /// 45 and 19, the shifts of xoshiro's rotation of `state[3]`, hidden from the optimizer
    /// (`black_box` at construction): with constant shifts LLVM recognizes the rotation,
    /// which AVX2 lacks for 64-bit lanes, and computes it one lane at a time (an extraction
    /// and an insertion a lane, a quarter of a draw's instructions); as two shifts by
    /// amounts it cannot see it stays two vector shifts and an or.
    rotation: (u32, u32),
}

impl<const L: usize> Streams<L> {
    /// Sample `first + l`'s generator in lane l, nothing read yet.
    pub fn new(seed: u64, first: usize) -> Self {
        let bytes = ChaCha8Rng::seed_from_u64(seed).get_seed();
        let key = std::array::from_fn(|i| {
            u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().expect("4 bytes"))
        });
        let stream = std::array::from_fn(|l| (first + l) as u64);
        let mut words = [[0u64; L]; BLOCK_WORDS];
        blocks(&key, 0, &stream, &mut words);
        let mut state = [[0u64; L]; 4];
        for l in 0..L {
            let mut lane: [u64; 4] = std::array::from_fn(|j| words[j][l]);
            if lane == [0; 4] {
                // As `rand_xoshiro` does with an all-zero seed (a fixed point of the
                // generator): the state of `seed_from_u64(0)`.
                lane = splitmix(0);
            }
            for j in 0..4 {
                state[j][l] = lane[j];
            }
        }
        Self {
            seed: bytes,
            stream,
            state,
            side: std::array::from_fn(|_| None),
            rotation: std::hint::black_box((45, 19)),
        }
    }

    /// The next word of every lane.
    #[inline(always)]
    pub fn take(&mut self) -> [u64; L] {
        let [s0, s1, s2, s3] = &mut self.state;
        let mut out = [0u64; L];
        for l in 0..L {
            out[l] = s0[l]
                .wrapping_add(s3[l])
                .rotate_left(23)
                .wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            // `s3.rotate_left(45)`.
            s3[l] = (s3[l] << self.rotation.0) | (s3[l] >> self.rotation.1);
        }
        out
    }

    /// The next word of lane l's side stream.
    #[inline(never)]
    pub fn side_word(&mut self, l: usize) -> u64 {
        let (seed, stream) = (self.seed, self.stream[l]);
        self.side[l]
            .get_or_insert_with(|| {
                let mut r = ChaCha8Rng::from_seed(seed);
                r.set_stream(SIDE + stream);
                r
            })
            .next_u64()
    }

    /// Lane l's side stream as a generator.
    pub fn side(&mut self, l: usize) -> Side<'_, L> {
        Side { streams: self, l }
    }
}

/// The xoshiro state that SplitMix64 seeded with `seed` gives (Vigna's recommended seeding,
/// and `rand_xoshiro`'s `seed_from_u64`).
fn splitmix(mut seed: u64) -> [u64; 4] {
    std::array::from_fn(|_| {
        seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    })
}

/// ChaCha8 block `counter` of stream `stream[l]` under `key` in every lane l, as 64-bit
/// words (little-endian pairs of its 32-bit words): `out[j][l]`. The body of the loop over
/// the lanes is straight-line code (the loop vectorizer takes innermost loops only).
#[inline(always)]
fn blocks<const L: usize>(
    key: &[u32; 8],
    counter: u64,
    stream: &[u64; L],
    out: &mut [[u64; L]; BLOCK_WORDS],
) {
    macro_rules! quarter {
        ($a:ident, $b:ident, $c:ident, $d:ident) => {
            $a = $a.wrapping_add($b);
            $d = ($d ^ $a).rotate_left(16);
            $c = $c.wrapping_add($d);
            $b = ($b ^ $c).rotate_left(12);
            $a = $a.wrapping_add($b);
            $d = ($d ^ $a).rotate_left(8);
            $c = $c.wrapping_add($d);
            $b = ($b ^ $c).rotate_left(7);
        };
    }
    macro_rules! double_round {
        ($x0:ident $x1:ident $x2:ident $x3:ident $x4:ident $x5:ident $x6:ident $x7:ident
         $x8:ident $x9:ident $x10:ident $x11:ident $x12:ident $x13:ident $x14:ident $x15:ident) => {
            quarter!($x0, $x4, $x8, $x12);
            quarter!($x1, $x5, $x9, $x13);
            quarter!($x2, $x6, $x10, $x14);
            quarter!($x3, $x7, $x11, $x15);
            quarter!($x0, $x5, $x10, $x15);
            quarter!($x1, $x6, $x11, $x12);
            quarter!($x2, $x7, $x8, $x13);
            quarter!($x3, $x4, $x9, $x14);
        };
    }
    let (c12, c13) = (counter as u32, (counter >> 32) as u32);
    for l in 0..L {
        let (s14, s15) = (stream[l] as u32, (stream[l] >> 32) as u32);
        let (mut x0, mut x1, mut x2, mut x3) = (SIGMA[0], SIGMA[1], SIGMA[2], SIGMA[3]);
        let (mut x4, mut x5, mut x6, mut x7) = (key[0], key[1], key[2], key[3]);
        let (mut x8, mut x9, mut x10, mut x11) = (key[4], key[5], key[6], key[7]);
        let (mut x12, mut x13, mut x14, mut x15) = (c12, c13, s14, s15);
        double_round!(x0 x1 x2 x3 x4 x5 x6 x7 x8 x9 x10 x11 x12 x13 x14 x15);
        double_round!(x0 x1 x2 x3 x4 x5 x6 x7 x8 x9 x10 x11 x12 x13 x14 x15);
        double_round!(x0 x1 x2 x3 x4 x5 x6 x7 x8 x9 x10 x11 x12 x13 x14 x15);
        double_round!(x0 x1 x2 x3 x4 x5 x6 x7 x8 x9 x10 x11 x12 x13 x14 x15);
        let word = |lo: u32, hi: u32| u64::from(lo) | (u64::from(hi) << 32);
        out[0][l] = word(x0.wrapping_add(SIGMA[0]), x1.wrapping_add(SIGMA[1]));
        out[1][l] = word(x2.wrapping_add(SIGMA[2]), x3.wrapping_add(SIGMA[3]));
        out[2][l] = word(x4.wrapping_add(key[0]), x5.wrapping_add(key[1]));
        out[3][l] = word(x6.wrapping_add(key[2]), x7.wrapping_add(key[3]));
        out[4][l] = word(x8.wrapping_add(key[4]), x9.wrapping_add(key[5]));
        out[5][l] = word(x10.wrapping_add(key[6]), x11.wrapping_add(key[7]));
        out[6][l] = word(x12.wrapping_add(c12), x13.wrapping_add(c13));
        out[7][l] = word(x14.wrapping_add(s14), x15.wrapping_add(s15));
    }
}

/// One lane's side stream as a generator: 64-bit words only (a `u32` is the low half of a
/// word, which the crate never asks for).
pub(crate) struct Side<'a, const L: usize> {
    streams: &'a mut Streams<L>,
    l: usize,
}

impl<const L: usize> TryRng for Side<'_, L> {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.streams.side_word(self.l) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.streams.side_word(self.l))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(8) {
            let w = self.streams.side_word(self.l).to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand_xoshiro::rand_core::{RngCore, SeedableRng as _};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn chacha(seed: u64, stream: u64) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        r
    }

    /// `rand_xoshiro`'s generator seeded with the first 32 bytes of ChaCha8 stream `stream`:
    /// what lane i of [`Streams`] must read for sample `stream`.
    pub(crate) fn reference(seed: u64, stream: u64) -> Xoshiro256PlusPlus {
        let mut c = chacha(seed, stream);
        let mut bytes = [0u8; 32];
        for chunk in bytes.chunks_mut(8) {
            chunk.copy_from_slice(&c.next_u64().to_le_bytes());
        }
        Xoshiro256PlusPlus::from_seed(bytes)
    }

    #[test]
    fn every_lane_reads_its_xoshiro_stream_and_chacha8_side_stream_in_order() {
        for (seed, first) in [(11, 5), (0, 0), (u64::MAX, 1 << 40)] {
            let mut streams = Streams::<3>::new(seed, first);
            let mut main: Vec<Xoshiro256PlusPlus> = (0..3)
                .map(|l| reference(seed, (first + l) as u64))
                .collect();
            let mut side: Vec<ChaCha8Rng> = (0..3)
                .map(|l| chacha(seed, SIDE + (first + l) as u64))
                .collect();
            for round in 0..300 {
                let w = streams.take();
                for l in 0..3 {
                    assert_eq!(w[l], main[l].next_u64(), "round {round} lane {l}");
                }
                let l = round % 3;
                for _ in 0..(round * 7) % 5 {
                    assert_eq!(streams.side(l).next_u64(), side[l].next_u64());
                }
            }
        }
    }

    #[test]
    fn the_zero_seeds_replacement_is_rand_xoshiros_and_the_lanes_differ() {
        let mut bytes = [0u8; 32];
        for (chunk, w) in bytes.chunks_mut(8).zip(splitmix(0)) {
            chunk.copy_from_slice(&w.to_le_bytes());
        }
        let mut ours = Xoshiro256PlusPlus::from_seed(bytes);
        let mut theirs = Xoshiro256PlusPlus::seed_from_u64(0);
        let mut zero = Xoshiro256PlusPlus::from_seed([0; 32]);
        for _ in 0..10 {
            let want = theirs.next_u64();
            assert_eq!(ours.next_u64(), want);
            assert_eq!(zero.next_u64(), want);
        }
        let mut streams = Streams::<4>::new(3, 0);
        let w = streams.take();
        for a in 0..4 {
            for b in a + 1..4 {
                assert_ne!(w[a], w[b], "lanes {a} and {b}");
            }
        }
    }
}
