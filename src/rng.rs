//! Random numbers: one xoshiro256++ stream per purpose, seeded by hashing its coordinates
//! (scene seed, pixel, sample, ...), so results never depend on thread count or order.

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng as _, SeedableRng};

/// A seeded random stream.
#[derive(Clone, Debug)]
pub struct Rng(Xoshiro256PlusPlus);

/// SplitMix64's finaliser: a bijective 64-bit mix, used to hash stream coordinates.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Rng {
    /// A stream for one seed.
    pub fn seeded(seed: u64) -> Self {
        Rng(Xoshiro256PlusPlus::seed_from_u64(mix(seed)))
    }

    /// The stream identified by `(seed, a, b)`, e.g. (scene seed, pixel, sample index).
    pub fn stream(seed: u64, a: u64, b: u64) -> Self {
        let h = mix(mix(mix(seed) ^ a).wrapping_add(0x9e37_79b9_7f4a_7c15) ^ b);
        Rng(Xoshiro256PlusPlus::seed_from_u64(h))
    }

    /// Uniform in [0, 1), 24 random bits.
    pub fn f32(&mut self) -> f32 {
        (self.0.next_u64() >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform integer in [0, n) (Lemire's multiply-shift; bias below 2^-64 · n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.0.next_u64() as u128 * n as u128) >> 64) as usize
    }
}
