//! Random numbers one at a time: a stream of the lanes' xoshiro256++ ([`LaneRng`]) at width
//! one, seeded by hashing its coordinates (scene seed, pixel, sample, ...), so results never
//! depend on thread count or order.

use crate::lanes::W1;
use crate::lanes::rng::{LaneRng, seeded_state, stream_state};
use crate::sampler::Draws;

/// A seeded random stream.
#[derive(Clone, Debug)]
pub struct Rng(Draws<W1>);

impl Rng {
    /// A stream for one seed.
    pub fn seeded(seed: u64) -> Self {
        Rng(Draws::independent(LaneRng::from_fn(|_| seeded_state(seed))))
    }

    /// The stream identified by `(seed, a, b)`, e.g. (scene seed, pixel, sample index).
    pub fn stream(seed: u64, a: u64, b: u64) -> Self {
        Rng(Draws::independent(LaneRng::from_fn(|_| {
            stream_state(seed, a, b)
        })))
    }

    /// Uniform in [0, 1), 24 random bits.
    pub fn f32(&mut self) -> f32 {
        self.0.extra(true)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform integer in [0, n) (Lemire's multiply-shift; bias below 2^-64 · n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.0.rng.next_word() as u128 * n as u128) >> 64) as usize
    }

    /// The stream as one lane of independent draws, for shading code.
    pub fn lane(&mut self) -> &mut Draws<W1> {
        &mut self.0
    }
}
