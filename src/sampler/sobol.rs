//! The padded Sobol sampler: every 1-D number and 2-D pair is taken from the first two
//! dimensions of an Owen-scrambled, shuffled Sobol sequence (Burley, "Practical Hash-based
//! Owen Scrambling", 2020), seeded by (pixel, dimension). Those two dimensions form a
//! (0,2)-sequence, which Owen scrambling keeps: every aligned run of 2^m samples of a
//! pixel puts one point into each elementary interval of area 2^-m, and so does every
//! prefix of 2^m samples, which the shuffle (an Owen scramble of the index's digits)
//! preserves.
//!
//! The building blocks are the `sobol_burley` crate's (its hash, its Laine–Karras-style
//! scramble, its 2^16-point tables for the first two dimensions: a test holds each equal),
//! written over the lane width so that eight samples take one pass of SIMD integer
//! operations; calling the crate's `sample` lane by lane measured at a sixth of the
//! independent sampler's speed on the packet backend. The first dimension's generator
//! matrix is the identity, the second's Pascal's triangle mod 2, whose product with a bit
//! vector is a superset sum over bit positions (Lucas' theorem): five shift-and-xor
//! steps. One hash per (pixel, dimension) seeds both the shuffle and, through cheap
//! mixes of it, the two output scrambles; the crate hashes each of the three.

use crate::lanes::{Bits, F, I, Int, Lanes, Real};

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

/// The first two dimensions (the second only for [`Dims::Both`]) of the sample whose
/// bit-reversed index is `index_rev`, in the sequence of seed `seed` (a hash, from
/// [`seed`]), as 32-bit fractions. The index's low 16 bits pick one of the tables' 2^16
/// points; its high bits only change the shuffle, so each run of 2^16 samples is a fresh
/// permutation of them.
#[inline(always)]
pub(super) fn sample<L: Lanes>(index_rev: I<L>, seed: I<L>, dims: Dims) -> [I<L>; 2] {
    let c = |x: u32| I::<L>::splat(x as i32);
    let shuffled_rev = owen_scramble_rev::<L>(index_rev, seed);
    // The shuffled index's low 16 bits, which the tables read.
    let shuffled = (shuffled_rev & c(0xffff_0000)).reverse_bits();
    let first = owen_scramble_rev::<L>(shuffled, scramble::<L>(seed, 16, 0x9c8f_2d3b));
    let second = match dims {
        Dims::First => I::<L>::splat(0),
        Dims::Both => owen_scramble_rev::<L>(
            pascal_rev::<L>(shuffled),
            scramble::<L>(seed, 15, 0x2c1b_3c6d),
        ),
    };
    [first.reverse_bits(), second.reverse_bits()]
}

/// An output scramble seed from the shuffle's: a cheap bijective mix of it.
#[inline(always)]
fn scramble<L: Lanes>(seed: I<L>, shift: i32, odd: u32) -> I<L> {
    (seed ^ seed.shr_logical(shift)).wrapping_mul(I::<L>::splat(odd as i32))
}

/// The seed of dimension `dim` in the pixel of key `key`.
#[inline(always)]
pub(super) fn seed<L: Lanes>(key: I<L>, dim: I<L>) -> I<L> {
    hash::<L>(key ^ dim.wrapping_mul(I::<L>::splat(0x9e37_79b9_u32 as i32)))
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

    /// The lanes' blocks are the crate's: its hash and scramble, and its tables of the
    /// first two dimensions (for every 16-bit index).
    #[test]
    fn blocks_match_sobol_burley() {
        use sobol_burley::parts;
        let mut x = 1u32;
        for _ in 0..100_000 {
            x = x.wrapping_mul(0x9e37_79b1).wrapping_add(0x7f4a_7c15);
            let y = x.rotate_left(13) ^ 0x1234_5678;
            assert_eq!(hash::<W1>(x as i32) as u32, parts::hash(x));
            assert_eq!(
                owen_scramble_rev::<W1>(x as i32, y as i32) as u32,
                parts::owen_scramble_rev(x, y)
            );
        }
        for i in 0..1u32 << 16 {
            let rev = i.reverse_bits();
            assert_eq!(i, parts::sobol_rev(rev, 0), "dimension 0, index {i}");
            assert_eq!(
                pascal_rev::<W1>(i as i32) as u32,
                parts::sobol_rev(rev, 1),
                "index {i}"
            );
        }
    }

    /// So a sample is the crate's composition of them, and both widths agree lane by lane.
    #[test]
    fn samples_are_the_crates_composition_at_both_widths() {
        use sobol_burley::parts;
        let idx = [0u32, 1, 2, 3, 1000, 40_000, 65_535, 70_000];
        let seeds = [5u32, u32::MAX, 0, 99, 1 << 30, 7, 123_456, 0x8000_0000];
        let rev = I::<W8>::from_fn(|l| idx[l].reverse_bits() as i32);
        let [a8, b8] = sample::<W8>(rev, I::<W8>::from_fn(|l| seeds[l] as i32), Dims::Both);
        for l in 0..8 {
            let (i, s) = (idx[l], seeds[l]);
            let shuffled_rev = parts::owen_scramble_rev(i.reverse_bits(), s);
            let mix = |k: u32, odd: u32| (s ^ (s >> k)).wrapping_mul(odd);
            let d0 =
                parts::owen_scramble_rev(parts::sobol_rev(shuffled_rev, 0), mix(16, 0x9c8f_2d3b));
            let d1 =
                parts::owen_scramble_rev(parts::sobol_rev(shuffled_rev, 1), mix(15, 0x2c1b_3c6d));
            let [a, b] = sample::<W1>(i.reverse_bits() as i32, s as i32, Dims::Both);
            assert_eq!(
                (a as u32, b as u32),
                (d0.reverse_bits(), d1.reverse_bits()),
                "lane {l}"
            );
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
