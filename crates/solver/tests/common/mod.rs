//! The solver tests' one seeded generator: ChaCha8 from a `u64` seed (portable, so every
//! machine draws the same problems), with the uniform draws and random matrices the tests
//! build their problems from. The unit tests of the kernels include this file too.

// Each test file uses a part of it.
#![allow(dead_code)]

use nalgebra::DMatrix;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded stream of uniform numbers.
pub struct TestRng(ChaCha8Rng);

impl TestRng {
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }

    /// Uniform in [0, 1), from the top 53 bits of a draw.
    pub fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        self.range(-1.0, 1.0)
    }

    /// A `rows x cols` matrix of [`Self::uniform`] entries, column by column.
    pub fn matrix(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| self.uniform())
    }
}
