//! The stratified sampler: each dimension's `n` samples of a pixel fall one into each of `n`
//! equal strata, jittered uniformly inside; a 2-D pair's fall one into each cell of an
//! `nx × ny = n` grid. Which sample takes which stratum is a permutation drawn per pixel
//! and dimension, so dimensions are not correlated with each other.

use super::{ONE_MINUS_EPSILON, Point, hash};

/// The strata of `n` samples: `n` for one dimension, an `nx × n/nx` grid for pairs, `nx`
/// the largest divisor of `n` not above √n.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Strata {
    pub n: u32,
    pub nx: u32,
}

impl Strata {
    pub fn new(n: u32) -> Strata {
        let n = n.max(1);
        let nx = (1..=n.isqrt())
            .rev()
            .find(|&d| n.is_multiple_of(d))
            .unwrap_or(1);
        Strata { n, nx }
    }
}

/// A sample's number. Sample indices past `n` start new sets of `n` strata, each shuffled
/// independently.
#[inline]
pub(super) fn value(p: &Point, s: Strata) -> f32 {
    let (set, k) = (p.index / s.n, p.index % s.n);
    let h = hash(p.key, p.dim, (set as u64) << 8 | 0x53);
    let stratum = permute(k, s.n, h);
    let jitter = unit(hash(
        p.key,
        p.dim,
        (p.index as u64) << 8 | 0x4a ^ p.component as u64,
    ));
    let (cell, cells) = match (p.pair, p.component) {
        (false, _) => (stratum, s.n),
        (true, 0) => (stratum % s.nx, s.nx),
        (true, _) => (stratum / s.nx, s.n / s.nx),
    };
    (((cell as f64 + jitter) / cells as f64) as f32).min(ONE_MINUS_EPSILON)
}

/// Uniform in [0, 1) from 53 bits of `h`.
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Element `i` of a permutation of `0..n` drawn by `seed`: a bijection of the `k`-bit
/// numbers (`2^k ≥ n`), walked along its cycle until it lands below `n` (which it must,
/// since `i < n` lies on the same cycle).
pub(super) fn permute(i: u32, n: u32, seed: u64) -> u32 {
    if n <= 1 {
        return 0;
    }
    let bits = 32 - (n - 1).leading_zeros();
    let mask = (u64::MAX >> (64 - bits)) as u32;
    let mut x = i;
    loop {
        x = scramble(x, bits, mask, seed);
        if x < n {
            return x;
        }
    }
}

/// A bijection of the `bits`-bit numbers: rounds of xor with a key, multiplication by an
/// odd number, and an xor-shift to the right, each invertible modulo `2^bits`.
#[inline]
fn scramble(mut x: u32, bits: u32, mask: u32, seed: u64) -> u32 {
    let shift = bits.div_ceil(2).max(1);
    for r in 0..3 {
        let k = (seed >> (r * 21)) as u32;
        x = (x ^ k) & mask;
        x = x.wrapping_mul(0x9e37_79b1 ^ (k << 1) | 1) & mask;
        if shift < bits {
            x ^= x >> shift;
        }
    }
    x
}
