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

    /// The stream of the run seeded with `seed` for `purpose` (a fixed
    /// tag: `"turbulence"`, `"latency"`, …) and `key` (what it belongs to:
    /// an agent's id, an edge `"from->to"`). The stream number is the
    /// 64-bit FNV-1a hash of `purpose`, a NUL byte and `key`: it depends on
    /// the names only, so a stream does not shift when an unrelated agent
    /// or edge is added, and it does not depend on the thread count or on
    /// the order streams are made in.
    pub fn keyed(seed: u64, purpose: &str, key: &str) -> Self {
        Self::new(seed, stream_key(purpose, key))
    }

    /// The next 64 random bits (e.g. to derive a seed).
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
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

    /// Two independent standard normal deviates by Marsaglia's polar
    /// method (a point uniform in the unit disc, drawn by rejection from
    /// the square: on average 2.55 uniforms, one logarithm and no
    /// trigonometry per pair), for noise drawn every step.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                return (u * f, v * f);
            }
        }
    }

    /// Fisher–Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.index(i + 1);
            items.swap(i, j);
        }
    }
}

/// Standard normal deviates one at a time from a [`Stream`], drawn in
/// pairs ([`Stream::normal_pair`]) with the second kept for the next call:
/// the sequence depends only on the stream and the number of calls.
pub struct Normals {
    stream: Stream,
    spare: Option<f64>,
}

impl Normals {
    /// Normals from `stream`.
    pub fn new(stream: Stream) -> Self {
        Normals {
            stream,
            spare: None,
        }
    }

    /// The next standard normal deviate.
    #[inline]
    pub fn draw(&mut self) -> f64 {
        match self.spare.take() {
            Some(x) => x,
            None => {
                let (a, b) = self.stream.normal_pair();
                self.spare = Some(b);
                a
            }
        }
    }
}

/// The stream number of [`Stream::keyed`]: FNV-1a (64-bit) over
/// `purpose`, a NUL byte, `key`.
pub fn stream_key(purpose: &str, key: &str) -> u64 {
    fnv1a(purpose.bytes().chain(std::iter::once(0)).chain(key.bytes()))
}

/// The 64-bit FNV-1a hash of `bytes`.
fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .into_iter()
        .fold(OFFSET, |h, b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyed_streams_depend_on_names_only() {
        // The published FNV-1a 64-bit test vectors.
        assert_eq!(fnv1a(*b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(*b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(*b"foobar"), 0x85944171f73967e8);
        assert_ne!(stream_key("latency", "F1"), stream_key("latency", "F2"));
        assert_ne!(stream_key("latency", "F1"), stream_key("loss", "F1"));
        // The separator: ("ab", "c") and ("a", "bc") are different streams.
        assert_ne!(stream_key("ab", "c"), stream_key("a", "bc"));
        let draw = |seed, p, k| {
            let mut s = Stream::keyed(seed, p, k);
            [s.uniform(), s.uniform(), s.uniform()]
        };
        assert_eq!(draw(7, "turbulence", "F3"), draw(7, "turbulence", "F3"));
        assert_ne!(draw(7, "turbulence", "F3"), draw(8, "turbulence", "F3"));
        assert_ne!(draw(7, "turbulence", "F3"), draw(7, "turbulence", "F4"));
    }

    #[test]
    fn normal_pairs_are_standard_normal_and_independent() {
        let mut n = Normals::new(Stream::keyed(3, "test", "normals"));
        let count = 400_000;
        let (mut s1, mut s2, mut s4, mut lag) = (0.0, 0.0, 0.0, 0.0);
        let mut prev = 0.0;
        let mut inside = 0usize;
        for _ in 0..count {
            let x = n.draw();
            s1 += x;
            s2 += x * x;
            s4 += x * x * x * x;
            lag += x * prev;
            prev = x;
            inside += usize::from(x.abs() < 1.0);
        }
        let c = count as f64;
        // Standard errors: mean 1/√n, variance √(2/n), fourth moment √(96/n),
        // lag-1 product 1/√n; 5 standard errors each.
        assert!((s1 / c).abs() < 5.0 / c.sqrt(), "mean {}", s1 / c);
        assert!(
            (s2 / c - 1.0).abs() < 5.0 * (2.0 / c).sqrt(),
            "var {}",
            s2 / c
        );
        assert!(
            (s4 / c - 3.0).abs() < 5.0 * (96.0 / c).sqrt(),
            "m4 {}",
            s4 / c
        );
        assert!((lag / c).abs() < 5.0 / c.sqrt(), "lag-1 {}", lag / c);
        // P(|x| < 1) = erf(1/√2) = 0.682689…
        let p = inside as f64 / c;
        assert!((p - 0.682_689_492).abs() < 5.0 * (0.2166 / c).sqrt(), "{p}");
    }
}
