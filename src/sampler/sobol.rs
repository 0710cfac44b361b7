//! The padded Sobol sampler: every 1-D number and 2-D pair is taken from the first two
//! dimensions of Burley's Owen-scrambled, shuffled Sobol sequence, seeded by (pixel,
//! dimension). Those two dimensions form a (0,2)-sequence, which Owen scrambling keeps:
//! every aligned run of 2^m samples of a pixel puts one point into each elementary
//! interval of area 2^-m, and so does every prefix of 2^m samples, which the shuffle (an
//! Owen scramble of the index's digits) preserves.
//!
//! The arithmetic is that of the `sobol_burley` crate's `sample(index, d, seed)` for
//! d = 0, 1, bit for bit (a test holds the two equal), written over the lane width so that
//! eight samples take one pass of SIMD integer operations: the crate computes one number
//! at a time with a table walk, which measured at a sixth of the independent sampler's
//! speed on the packet backend. Here the first dimension's generator matrix is the
//! identity and the second's is Pascal's triangle mod 2, whose product with a bit vector
//! is a superset sum over bit positions (Lucas' theorem): five shift-and-xor steps.

use crate::lanes::{Bits, F, I, Int, Lanes, Real};

/// Indices of one scrambling: the crate's sequence holds 2^16 points; sample indices
/// `k · 2^16 ..` take the scrambling of another seed.
const PERIOD_BITS: i32 = 16;

/// Burley's hash (the crate's `hash`): a 32-bit mix, nonzero at zero.
#[inline(always)]
fn hash<L: Lanes>(n: I<L>) -> I<L> {
    let c = |x: u32| I::<L>::splat(x as i32);
    let mut n = n ^ c(0xe6fe_3beb);
    n = n ^ n.shr_logical(16);
    n = n.wrapping_mul(c(0x7feb_352d));
    n = n ^ n.shr_logical(15);
    n = n.wrapping_mul(c(0x846c_a68b));
    n ^ n.shr_logical(16)
}

/// The crate's Laine–Karras-style Owen scramble, on bit-reversed numbers: each bit of
/// `n_rev` flipped by a hash of the bits below it (the digits above it, unreversed).
#[inline(always)]
fn owen_scramble_rev<L: Lanes>(n_rev: I<L>, scramble: I<L>) -> I<L> {
    let c = |x: u32| I::<L>::splat(x as i32);
    let mut n = n_rev ^ n_rev.wrapping_mul(c(0x3d20_adea));
    n = n.wrapping_add(scramble);
    n = n.wrapping_mul(scramble.shr_logical(16) | c(1));
    n = n ^ n.wrapping_mul(c(0x0552_6c56));
    n ^ n.wrapping_mul(c(0x53a2_2864))
}

/// The second Sobol dimension of index `i`, bit-reversed: bit `q` is the xor of the
/// index's bits `j ⊇ q` (as 5-bit numbers), C(j, q) being odd exactly then.
#[inline(always)]
fn pascal_rev<L: Lanes>(i: I<L>) -> I<L> {
    const NO_BIT: [u32; 5] = [
        0x5555_5555,
        0x3333_3333,
        0x0f0f_0f0f,
        0x00ff_00ff,
        0x0000_ffff,
    ];
    let mut y = i;
    for (b, m) in NO_BIT.iter().enumerate() {
        y = y ^ (y.shr_logical(1 << b) & I::<L>::splat(*m as i32));
    }
    y
}

/// Which of the first two dimensions to make.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Dims {
    First,
    Both,
}

/// The first two dimensions (the second only for [`Dims::Both`]) of sample `index` of the
/// sequence scrambled by `seed`, as 32-bit fractions (the crate's `sample(index, 0 | 1,
/// seed)` before its conversion to float), for indices below 2^16.
#[inline(always)]
pub(super) fn sample<L: Lanes>(index: I<L>, seed: I<L>, dims: Dims) -> [I<L>; 2] {
    let c = |x: u32| I::<L>::splat(x as i32);
    let shuffled_rev =
        owen_scramble_rev::<L>(index.reverse_bits(), hash::<L>(seed ^ c(0x79c6_8e4a)));
    // The crate's table walk reads the top 16 bits: the index's low 16, shuffled.
    let shuffled = (shuffled_rev & c(0xffff_0000)).reverse_bits();
    let seed = seed.wrapping_mul(c(0x9c8f_2d3b));
    let first = owen_scramble_rev::<L>(shuffled, hash::<L>(seed ^ c(0x912f_69ba))).reverse_bits();
    let second = match dims {
        Dims::First => I::<L>::splat(0),
        Dims::Both => {
            owen_scramble_rev::<L>(pascal_rev::<L>(shuffled), hash::<L>(seed ^ c(0x174f_18ab)))
                .reverse_bits()
        }
    };
    [first, second]
}

/// The scrambling seed of sample `index` of dimension `dim` in the pixel of key `key`, and
/// the index within its period.
#[inline(always)]
pub(super) fn seed<L: Lanes>(key: I<L>, dim: I<L>, index: I<L>) -> (I<L>, I<L>) {
    let c = |x: u32| I::<L>::splat(x as i32);
    let period = index.shr_logical(PERIOD_BITS);
    let s = hash::<L>(key ^ dim.wrapping_mul(c(0x9e37_79b9)));
    let s = hash::<L>(s ^ period.wrapping_mul(c(0x85eb_ca6b)));
    (s, index & c((1 << PERIOD_BITS) - 1))
}

/// A 32-bit fraction as a float in [0, 1): its top 24 bits.
#[inline(always)]
pub(super) fn unit<L: Lanes>(x: I<L>) -> F<L> {
    F::<L>::from_int(x.shr_logical(8)) * F::<L>::splat(1.0 / (1u32 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{W1, W8};

    /// Both widths make the crate's numbers, bit for bit.
    #[test]
    fn matches_sobol_burley() {
        let mut k = 0u32;
        for seed in [0u32, 1, 0xdead_beef, 0x8000_0000, 12345] {
            for index in (0..1u32 << 16).step_by(7).chain([65535]) {
                let [a, b] = sample::<W1>(index as i32, seed as i32, Dims::Both);
                for (d, got) in [(0, a), (1, b)] {
                    let want = sobol_burley::sample(index, d, seed);
                    let got = ((got as u32) >> 9) as f32 * (1.0 / (1u32 << 23) as f32);
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "index {index} dim {d} seed {seed}"
                    );
                }
                k += 1;
            }
        }
        assert!(k > 40_000);
        let idx = [0i32, 1, 2, 3, 1000, 40_000, 65_535, 77];
        let seeds = [5i32, -1, 0, 99, 1 << 30, 7, 123_456, -77];
        let [a8, b8] = sample::<W8>(
            I::<W8>::from_fn(|l| idx[l]),
            I::<W8>::from_fn(|l| seeds[l]),
            Dims::Both,
        );
        for l in 0..8 {
            let [a, b] = sample::<W1>(idx[l], seeds[l], Dims::Both);
            assert_eq!((a8.lane(l), b8.lane(l)), (a, b), "lane {l}");
        }
    }

    /// Unscrambled, the two dimensions are Sobol's published first points, in index order
    /// (generators that step in Gray-code order list the same points in another order).
    #[test]
    fn unscrambled_points_are_sobols() {
        let want = [
            (0.0, 0.0),
            (0.5, 0.5),
            (0.25, 0.75),
            (0.75, 0.25),
            (0.125, 0.625),
            (0.625, 0.125),
            (0.375, 0.375),
            (0.875, 0.875),
        ];
        for (i, (x, y)) in want.into_iter().enumerate() {
            let first = (i as i32).reverse_bits();
            let second = pascal_rev::<W1>(i as i32).reverse_bits();
            let f = |v: i32| v as u32 as f64 / 4_294_967_296.0;
            assert_eq!((f(first), f(second)), (x, y), "point {i}");
        }
    }

    /// The lanes' bit reversal is the scalar one.
    #[test]
    fn lanes_reverse_bits() {
        let v: [i32; 8] = [0, 1, -1, 0x1234_5678, i32::MIN, 0x0f0f_0f0f, 77, -123_456];
        let r = I::<W8>::from_fn(|l| v[l]).reverse_bits();
        for (l, x) in v.iter().enumerate() {
            assert_eq!(r.lane(l), x.reverse_bits(), "lane {l}");
        }
    }
}
