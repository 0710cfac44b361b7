//! xoshiro256++ in lanes: one independent stream per lane, every lane's numbers exactly
//! those of `rand_xoshiro`'s `Xoshiro256PlusPlus` seeded by `seed_from_u64` (the tests'
//! reference). At width 1 a word is a `u64`; at width 8 a word is eight `u64`s kept
//! as low and high `u32x8` halves, so that the state moves between packets with the same
//! 32-bit lane permutes as every other per-path field.

use std::ops::BitXor;

use wide::{f32x8, i32x8, u32x8};

use super::real::{Mask, Real};
use super::{F, Lanes, M};

/// 64-bit words of a width.
pub trait Word: Copy + std::fmt::Debug + Default + BitXor<Output = Self> + Send + Sync {
    type F: Real<Elem = f32>;
    fn wrapping_add(self, o: Self) -> Self;
    fn shl17(self) -> Self;
    fn rotl23(self) -> Self;
    fn rotl45(self) -> Self;
    /// The top 24 bits over 2²⁴: uniform in [0, 1).
    fn unit(self) -> Self::F;
    /// `a` where `m` is set, else `b`.
    fn select(m: <Self::F as Real>::Mask, a: Self, b: Self) -> Self;
    fn from_fn(f: impl FnMut(usize) -> u64) -> Self;
    fn lane(self, l: usize) -> u64;
}

impl Word for u64 {
    type F = f32;

    #[inline(always)]
    fn wrapping_add(self, o: u64) -> u64 {
        u64::wrapping_add(self, o)
    }

    #[inline(always)]
    fn shl17(self) -> u64 {
        self << 17
    }

    #[inline(always)]
    fn rotl23(self) -> u64 {
        self.rotate_left(23)
    }

    #[inline(always)]
    fn rotl45(self) -> u64 {
        self.rotate_left(45)
    }

    #[inline(always)]
    fn unit(self) -> f32 {
        (self >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    #[inline(always)]
    fn select(m: bool, a: u64, b: u64) -> u64 {
        if m { a } else { b }
    }

    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> u64) -> u64 {
        f(0)
    }

    #[inline(always)]
    fn lane(self, _: usize) -> u64 {
        self
    }
}

/// Eight `u64` lanes as their low and high halves.
#[derive(Clone, Copy, Debug, Default)]
pub struct Word8 {
    pub lo: u32x8,
    pub hi: u32x8,
}

impl BitXor for Word8 {
    type Output = Word8;
    #[inline(always)]
    fn bitxor(self, o: Word8) -> Word8 {
        Word8 {
            lo: self.lo ^ o.lo,
            hi: self.hi ^ o.hi,
        }
    }
}

impl Word8 {
    /// Rotation left by `k` in 1..32.
    #[inline(always)]
    fn rotl_small(lo: u32x8, hi: u32x8, k: u32) -> Word8 {
        Word8 {
            lo: (lo << k) | (hi >> (32 - k)),
            hi: (hi << k) | (lo >> (32 - k)),
        }
    }
}

impl Word for Word8 {
    type F = f32x8;

    #[inline(always)]
    fn wrapping_add(self, o: Word8) -> Word8 {
        let lo = self.lo + o.lo;
        // The carry out of the low half: the sum wrapped below an addend. The compare gives
        // all bits (-1) where it did.
        let carry = lo.simd_lt(self.lo);
        Word8 {
            lo,
            hi: self.hi + o.hi - carry,
        }
    }

    #[inline(always)]
    fn shl17(self) -> Word8 {
        Word8 {
            lo: self.lo << 17,
            hi: (self.hi << 17) | (self.lo >> 15),
        }
    }

    #[inline(always)]
    fn rotl23(self) -> Word8 {
        Word8::rotl_small(self.lo, self.hi, 23)
    }

    #[inline(always)]
    fn rotl45(self) -> Word8 {
        // 45 = 32 + 13: the halves swap, then rotate by 13.
        Word8::rotl_small(self.hi, self.lo, 13)
    }

    #[inline(always)]
    fn unit(self) -> f32x8 {
        let top: i32x8 = wide::bytemuck::cast(self.hi >> 8);
        f32x8::from_i32x8(top) * f32x8::splat(1.0 / (1u32 << 24) as f32)
    }

    #[inline(always)]
    fn select(m: f32x8, a: Word8, b: Word8) -> Word8 {
        let m: u32x8 = wide::bytemuck::cast(m);
        Word8 {
            lo: m.select(a.lo, b.lo),
            hi: m.select(a.hi, b.hi),
        }
    }

    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> u64) -> Word8 {
        let (mut lo, mut hi) = ([0u32; 8], [0u32; 8]);
        for l in 0..8 {
            let x = f(l);
            (lo[l], hi[l]) = (x as u32, (x >> 32) as u32);
        }
        Word8 {
            lo: u32x8::new(lo),
            hi: u32x8::new(hi),
        }
    }

    #[inline(always)]
    fn lane(self, l: usize) -> u64 {
        self.lo.as_array()[l] as u64 | (self.hi.as_array()[l] as u64) << 32
    }
}

/// SplitMix64's finaliser: a bijective 64-bit mix, used to hash stream coordinates.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The xoshiro256++ state of the stream identified by `(seed, a, b)`, e.g. (scene seed,
/// pixel, sample index).
pub fn stream_state(seed: u64, a: u64, b: u64) -> [u64; 4] {
    let h = mix(mix(mix(seed) ^ a).wrapping_add(GOLDEN) ^ b);
    seed_from_u64(h)
}

/// The state of a stream for one seed.
pub fn seeded_state(seed: u64) -> [u64; 4] {
    seed_from_u64(mix(seed))
}

/// SplitMix64's increment (2⁶⁴ / φ).
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// The state `rand_xoshiro`'s `Xoshiro256PlusPlus::seed_from_u64(x)` starts from: four
/// outputs of SplitMix64 seeded with `x` (a test holds the two equal). Written out as the
/// arithmetic it is, since it runs once a sample.
fn seed_from_u64(x: u64) -> [u64; 4] {
    std::array::from_fn(|k| mix(x.wrapping_add(GOLDEN.wrapping_mul(k as u64 + 1))))
}

/// One random stream per lane.
#[derive(Clone, Copy, Debug, Default)]
pub struct LaneRng<L: Lanes> {
    pub s: [L::W; 4],
}

impl<L: Lanes> LaneRng<L> {
    /// Lane `l` takes the stream of state `state(l)`.
    #[inline(always)]
    pub fn from_fn(mut state: impl FnMut(usize) -> [u64; 4]) -> Self {
        // Plain loops rather than `array::from_fn`: this runs once a sample, inside
        // integrator loops too large for the compiler to inline `from_fn`'s closures into.
        let mut s = [[0u64; 8]; 4];
        for l in 0..L::N {
            for (word, x) in s.iter_mut().zip(state(l)) {
                word[l] = x;
            }
        }
        let word = |k: usize| L::W::from_fn(|l| s[k][l]);
        LaneRng {
            s: [word(0), word(1), word(2), word(3)],
        }
    }

    /// The next 64-bit word of every stream.
    #[inline(always)]
    pub fn next_word(&mut self) -> L::W {
        let [s0, s1, s2, s3] = self.s;
        let result = s0.wrapping_add(s3).rotl23().wrapping_add(s0);
        let t = s1.shl17();
        let s2 = s2 ^ s0;
        let s3 = s3 ^ s1;
        let s1 = s1 ^ s2;
        let s0 = s0 ^ s3;
        let s2 = s2 ^ t;
        self.s = [s0, s1, s2, s3.rotl45()];
        result
    }

    /// A uniform number in [0, 1) from every stream (24 random bits).
    #[inline(always)]
    pub fn f32(&mut self) -> F<L> {
        self.next_word().unit()
    }

    /// A uniform number in [0, 1) from the streams of the lanes in `m`; the others do not
    /// advance (their lanes of the answer are meaningless).
    #[inline(always)]
    pub fn f32_in(&mut self, m: M<L>) -> F<L> {
        if m.all() {
            return self.f32();
        }
        let old = self.s;
        let u = self.f32();
        for (new, old) in self.s.iter_mut().zip(old) {
            *new = L::W::select(m, *new, old);
        }
        u
    }

    /// Lane `l`'s state.
    pub fn lane(&self, l: usize) -> [u64; 4] {
        self.s.map(|w| w.lane(l))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{W1, W8};
    use rand_xoshiro::Xoshiro256PlusPlus;
    use rand_xoshiro::rand_core::{Rng as _, SeedableRng};

    /// Every lane of both widths draws exactly `rand_xoshiro`'s numbers, also when lanes
    /// skip draws.
    #[test]
    fn lanes_draw_rand_xoshiros_streams() {
        let seeds: [u64; 8] = std::array::from_fn(|l| l as u64 * 7919 + 3);
        let mut reference: Vec<Xoshiro256PlusPlus> = seeds
            .iter()
            .map(|&s| Xoshiro256PlusPlus::seed_from_u64(mix(s)))
            .collect();
        let mut one: Vec<LaneRng<W1>> = seeds
            .iter()
            .map(|&s| LaneRng::<W1>::from_fn(|_| seeded_state(s)))
            .collect();
        let mut eight = LaneRng::<W8>::from_fn(|l| seeded_state(seeds[l]));
        for round in 0..10_000u32 {
            // Lane l draws in rounds where bit l of the round number's hash is set.
            let pattern =
                (round.wrapping_mul(2_654_435_761) >> 7) as u8 | ((round % 3 == 0) as u8 * 0xff);
            let m = <f32x8 as Mask>::from_bitmask(pattern as u32);
            let got = eight.f32_in(m);
            for l in 0..8 {
                if pattern & (1 << l) == 0 {
                    continue;
                }
                let want = (reference[l].next_u64() >> 40) as f32 * (1.0 / (1u32 << 24) as f32);
                assert_eq!(
                    got.as_array()[l].to_bits(),
                    want.to_bits(),
                    "round {round} lane {l}"
                );
                assert_eq!(
                    one[l].f32().to_bits(),
                    want.to_bits(),
                    "round {round} lane {l}"
                );
            }
        }
    }

    /// The seeding starts every stream where `rand_xoshiro`'s `seed_from_u64` does, for
    /// seeds spread over the whole 64-bit range (zero included).
    #[test]
    fn seeding_matches_rand_xoshiros_seed_from_u64() {
        let mut x = 0u64;
        for k in 0..10_000u64 {
            let want = Xoshiro256PlusPlus::seed_from_u64(x);
            let mut got = LaneRng::<W1>::from_fn(|_| seed_from_u64(x));
            let mut want = want;
            for _ in 0..4 {
                assert_eq!(got.next_word(), want.next_u64(), "seed {x:#x}");
            }
            x = mix(x ^ k).wrapping_add(k << 40);
        }
    }
}
