//! Reproducible random numbers: one seed per run, independent ChaCha8
//! streams (`set_stream`) per use, so results do not depend on the thread
//! count or on the order in which streams are drawn.

use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};

/// A reproducible stream of random numbers: ChaCha8 seeded from a run's
/// seed, on a numbered stream (an optimizer's generation, a generator's
/// purpose, an agent, an edge). The conversions below are written out here
/// so that the sequence depends only on ChaCha8's output words, not on a
/// crate's sampling algorithms.
pub struct Stream(ChaCha8Rng);

impl Stream {
    /// The stream `stream` of the run seeded with `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self(rng)
    }

    /// Uniform in `[0, 1)`, 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform index in `0..n` (`n ≥ 1`), by multiply-shift (bias < 2⁻⁵⁰).
    pub fn index(&mut self, n: usize) -> usize {
        ((u128::from(self.0.next_u64()) * n as u128) >> 64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal deviate (Box–Muller, one of the pair).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Fisher–Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.index(i + 1);
            items.swap(i, j);
        }
    }
}
