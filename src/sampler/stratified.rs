//! The stratified sampler: each dimension's `n` samples of a pixel fall one into each of `n`
//! equal strata, jittered uniformly inside; a 2-D pair's fall one into each cell of an
//! `nx × ny = n` grid. Which sample takes which stratum is a permutation drawn per pixel
//! and dimension, so dimensions are not correlated with each other.

use super::{ONE_MINUS_EPSILON, Point, hash};

/// The strata of `n` samples: `n` for one dimension, an `nx × n/nx` grid for pairs, `nx`
/// the largest divisor of `n` not above √n.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Strata {
    pub n: u32,
    pub nx: u32,
    /// `1/n`, `1/nx` and `nx/n`, so that a number costs no division.
    inv: [f64; 3],
}

impl Strata {
    pub fn new(n: u32) -> Strata {
        let n = n.max(1);
        let nx = (1..=n.isqrt())
            .rev()
            .find(|&d| n.is_multiple_of(d))
            .unwrap_or(1);
        let inv = [1.0 / n as f64, 1.0 / nx as f64, nx as f64 / n as f64];
        Strata { n, nx, inv }
    }
}

/// A sample's number (and, for `both`, its pair's second). Sample indices past `n` start
/// new sets of `n` strata, each shuffled independently.
#[inline]
pub(super) fn value(p: &Point, s: Strata, both: bool) -> [f32; 2] {
    let (set, k) = match p.index < s.n {
        true => (0, p.index),
        false => (p.index / s.n, p.index % s.n),
    };
    let h = hash(p.key, p.dim, set as u64);
    let stratum = permute(k, s.n, h);
    let jittered = |cell: u32, inv: f64, c: u32| {
        let jitter = unit(mix32(
            (h >> 32) as u32 ^ p.index.wrapping_mul(0x9e37_79b9) ^ c,
        ));
        (((cell as f64 + jitter) * inv) as f32).min(ONE_MINUS_EPSILON)
    };
    if !p.pair {
        return [jittered(stratum, s.inv[0], 0), 0.0];
    }
    // The grid's row, exactly: stratum < 2^32 and nx ≤ 2^16, so the f64 quotient is
    // within 2^-20 of the integer it floors to.
    let row = ((stratum as f64 + 0.5) * s.inv[1]) as u32;
    let second = if both {
        jittered(row, s.inv[2], 1)
    } else {
        0.0
    };
    [jittered(stratum - row * s.nx, s.inv[1], 0), second]
}

/// A 32-bit mix (Burley's hash).
#[inline]
fn mix32(mut n: u32) -> u32 {
    n ^= 0xe6fe_3beb;
    n ^= n >> 16;
    n = n.wrapping_mul(0x7feb_352d);
    n ^= n >> 15;
    n = n.wrapping_mul(0x846c_a68b);
    n ^ (n >> 16)
}

/// Uniform in [0, 1) from the 32 bits of `h`.
#[inline]
fn unit(h: u32) -> f64 {
    h as f64 * (1.0 / 4_294_967_296.0)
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
    for r in 0..2 {
        let k = (seed >> (r * 21)) as u32;
        x = (x ^ k) & mask;
        x = x.wrapping_mul(0x9e37_79b1 ^ (k << 1) | 1) & mask;
        if shift < bits {
            x ^= x >> shift;
        }
    }
    x
}
