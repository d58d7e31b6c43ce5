//! The random words of `L` samples side by side. Sample i reads ChaCha8 stream i (that of
//! `rand_chacha`'s `ChaCha8Rng` seeded with the seed, `set_stream(i)`, its 64-bit words in
//! order) one word per draw, with all lanes in step; this module computes those words
//! itself, a block of every lane at a time in one loop over the lanes whose body is the
//! whole block function written out (no inner loop), which the compiler vectorizes across
//! lanes, into a buffer laid out by word, so that a draw reads one word of every lane with
//! one vector load. The rare draw that needs more than one word (the Ziggurat's wedges and
//! tail) takes the others from the sample's side stream, ChaCha8 stream `2^63 + i`
//! ([`SIDE`]), so that the lanes never fall out of step.
//!
//! ## Reference
//!
//! Bernstein, D. J. (2008), "ChaCha, a variant of Salsa20" (8 rounds here).

use std::convert::Infallible;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng, TryRng};

/// The side stream of sample i is stream `SIDE + i`.
pub const SIDE: u64 = 1 << 63;

/// Blocks of every lane computed at a time.
const BLOCKS: usize = 2;
/// 64-bit words of one ChaCha block.
const BLOCK_WORDS: usize = 8;
/// Words buffered per lane.
const WORDS: usize = BLOCKS * BLOCK_WORDS;

const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// The streams of samples `first .. first + L` and their buffered words.
pub(crate) struct Streams<const L: usize> {
    seed: [u8; 32],
    key: [u32; 8],
    stream: [u64; L],
    /// The next block of every lane (the lanes are in step).
    counter: u64,
    /// `words[j][l]` for `j >= next`: lane l's next words, in order.
    words: [[u64; L]; WORDS],
    next: usize,
    side: [Option<ChaCha8Rng>; L],
}

impl<const L: usize> Streams<L> {
    /// Stream `first + l` of ChaCha8 seeded with `seed` in lane l, nothing read yet.
    pub fn new(seed: u64, first: usize) -> Self {
        let bytes = ChaCha8Rng::seed_from_u64(seed).get_seed();
        Self {
            seed: bytes,
            key: std::array::from_fn(|i| {
                u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().expect("4 bytes"))
            }),
            stream: std::array::from_fn(|l| (first + l) as u64),
            counter: 0,
            words: [[0; L]; WORDS],
            next: WORDS,
            side: std::array::from_fn(|_| None),
        }
    }

    /// The next word of every lane.
    #[inline(always)]
    pub fn take(&mut self) -> [u64; L] {
        if self.next == WORDS {
            self.refill();
        }
        let w = self.words[self.next];
        self.next += 1;
        w
    }

    /// The next blocks of every lane.
    #[inline(always)]
    fn refill(&mut self) {
        for b in 0..BLOCKS {
            let counter = self.counter + b as u64;
            let mut out = [[0u64; L]; BLOCK_WORDS];
            blocks(&self.key, counter, &self.stream, &mut out);
            self.words[b * BLOCK_WORDS..(b + 1) * BLOCK_WORDS].copy_from_slice(&out);
        }
        self.counter += BLOCKS as u64;
        self.next = 0;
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
mod tests {
    use super::*;

    fn reference(seed: u64, stream: u64) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        r
    }

    #[test]
    fn every_lane_reads_its_chacha8_stream_and_side_stream_in_order() {
        for (seed, first) in [(11, 5), (0, 0), (u64::MAX, 1 << 40)] {
            let mut streams = Streams::<3>::new(seed, first);
            let mut main: Vec<ChaCha8Rng> = (0..3)
                .map(|l| reference(seed, (first + l) as u64))
                .collect();
            let mut side: Vec<ChaCha8Rng> = (0..3)
                .map(|l| reference(seed, SIDE + (first + l) as u64))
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
}
