//! The random words of `L` samples side by side: one ChaCha8 stream per sample, read in
//! bulk (a ChaCha refill of 32 words at a time) into a buffer laid out by word, so that the
//! fast path of a draw reads one word of every lane with one vector load.
//!
//! Every lane's words are its stream's 64-bit words in stream order (each the little-endian
//! pair of 32-bit ChaCha words, as `next_u64` returns them): the buffer only changes when a
//! word is generated, never which word a draw gets. A lane that needs words of its own (the
//! Ziggurat's rare slow path, a rejected candidate) takes them from its column, which then
//! moves up by one and is topped up from the lane's stream, so the other lanes' words stay
//! where they are and all lanes keep one common cursor.

use std::convert::Infallible;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng, TryRng};

/// Words buffered per lane: one ChaCha8 refill (four blocks of 64 bytes).
const WORDS: usize = 32;

/// The streams of samples `first .. first + L` and their buffered words.
pub(crate) struct Streams<const L: usize> {
    rngs: [ChaCha8Rng; L],
    /// `words[j][l]`: lane l's word `j - next` ahead of its next one (for `j >= next`).
    words: [[u64; L]; WORDS],
    next: usize,
}

impl<const L: usize> Streams<L> {
    /// Stream `first + l` of ChaCha8 seeded with `seed` in lane l, nothing buffered yet.
    pub fn new(seed: u64, first: usize) -> Self {
        Self {
            rngs: std::array::from_fn(|l| {
                let mut r = ChaCha8Rng::seed_from_u64(seed);
                r.set_stream((first + l) as u64);
                r
            }),
            words: [[0; L]; WORDS],
            next: WORDS,
        }
    }

    /// Lane l's generator itself, for set-up code that reads it directly; only while nothing
    /// is buffered, so that its position is the lane's.
    pub fn rng(&mut self, l: usize) -> &mut ChaCha8Rng {
        assert_eq!(
            self.next, WORDS,
            "a lane's generator read with words buffered"
        );
        &mut self.rngs[l]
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

    #[inline(never)]
    fn refill(&mut self) {
        let mut bytes = [0u8; WORDS * 8];
        for (l, rng) in self.rngs.iter_mut().enumerate() {
            rng.fill_bytes(&mut bytes);
            for (w, b) in self.words.iter_mut().zip(bytes.chunks_exact(8)) {
                w[l] = u64::from_le_bytes(b.try_into().expect("8 bytes"));
            }
        }
        self.next = 0;
    }

    /// The next word of lane l alone.
    #[inline(never)]
    pub fn lane_word(&mut self, l: usize) -> u64 {
        if self.next == WORDS {
            return self.rngs[l].next_u64();
        }
        let w = self.words[self.next][l];
        for j in self.next..WORDS - 1 {
            self.words[j][l] = self.words[j + 1][l];
        }
        self.words[WORDS - 1][l] = self.rngs[l].next_u64();
        w
    }

    /// Lane l as a generator of its own (its words only, through [`Self::lane_word`]).
    pub fn lane(&mut self, l: usize) -> Lane<'_, L> {
        Lane { streams: self, l }
    }
}

/// One lane of [`Streams`] as a generator: 64-bit words only (a `u32` is the low half of a
/// word, which the crate never asks for).
pub(crate) struct Lane<'a, const L: usize> {
    streams: &'a mut Streams<L>,
    l: usize,
}

impl<const L: usize> TryRng for Lane<'_, L> {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.streams.lane_word(self.l) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.streams.lane_word(self.l))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(8) {
            let w = self.streams.lane_word(self.l).to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lane_reads_its_own_stream_in_order_whatever_the_mix_of_reads() {
        let mut streams = Streams::<3>::new(11, 5);
        let mut reference: Vec<ChaCha8Rng> = (0..3)
            .map(|l| {
                let mut r = ChaCha8Rng::seed_from_u64(11);
                r.set_stream(5 + l as u64);
                r
            })
            .collect();
        for round in 0..200 {
            let w = streams.take();
            for l in 0..3 {
                assert_eq!(w[l], reference[l].next_u64(), "round {round} lane {l}");
            }
            // Lane (round % 3) reads a few words of its own.
            let l = round % 3;
            for _ in 0..round % 4 {
                assert_eq!(streams.lane(l).next_u64(), reference[l].next_u64());
            }
        }
    }
}
