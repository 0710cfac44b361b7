//! The stratified sampler: each dimension's `n` samples of a pixel fall one into each of `n`
//! equal strata, jittered uniformly inside; a 2-D pair's fall one into each cell of an
//! `nx × ny = n` grid. Which sample takes which stratum is a permutation drawn per pixel
//! and dimension, so dimensions are not correlated with each other.

use super::{ONE_MINUS_EPSILON, Point, hash};
use crate::lanes::{Bits, D, F, I, Int, Lanes, M, Mask, Real};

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

/// The numbers [`value`] makes, in lanes, for samples of the first set of strata
/// (`index < n` in the lanes of `m`; the other lanes' numbers are meaningless): the same
/// arithmetic, so each lane's numbers are bit for bit [`value`]'s, but the permutation
/// walks all lanes at once and the jitter's f64 arithmetic runs in f64 lanes. Integers
/// pass to and from f64 as 16-bit halves, which f32 holds exactly.
#[inline]
pub(super) fn values<L: Lanes>(p: LanePoint<L>, s: Strata, both: bool, m: M<L>) -> [F<L>; 2] {
    let index = I::<L>::select(m, p.index, I::<L>::splat(0));
    let h: [u64; 8] = std::array::from_fn(|l| match l < L::N {
        true => hash(p.key.lane(l) as u32, p.dim.lane(l) as u32, 0),
        false => 0,
    });
    let lo = I::<L>::from_fn(|l| h[l] as u32 as i32);
    let hi = I::<L>::from_fn(|l| (h[l] >> 32) as u32 as i32);
    let stratum = permute_lanes::<L>(index, s.n, lo, hi);
    let salt = hi ^ index.wrapping_mul(I::<L>::splat(0x9e37_79b9_u32 as i32));
    let jittered = |cell: I<L>, inv: f64, c: i32| {
        let jitter = to_f64::<L>(mix32_lanes::<L>(salt ^ I::<L>::splat(c)))
            * D::<L>::splat(1.0 / 4_294_967_296.0);
        L::narrow((to_f64::<L>(cell) + jitter) * D::<L>::splat(inv))
            .min(F::<L>::splat(ONE_MINUS_EPSILON))
    };
    if !p.pair {
        return [jittered(stratum, s.inv[0], 0), F::<L>::zero()];
    }
    let row = to_int::<L>((to_f64::<L>(stratum) + D::<L>::splat(0.5)) * D::<L>::splat(s.inv[1]));
    let second = match both {
        true => jittered(row, s.inv[2], 1),
        false => F::<L>::zero(),
    };
    let col = stratum - row * I::<L>::splat(s.nx as i32);
    [jittered(col, s.inv[1], 0), second]
}

/// Where each lane's stratified number lies (see [`Point`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct LanePoint<L: Lanes> {
    pub key: I<L>,
    pub index: I<L>,
    pub dim: I<L>,
    pub pair: bool,
}

/// Whether [`values`] makes the numbers of `n` strata: its integers stay below 2³¹.
pub(super) fn lanes_cover(s: Strata) -> bool {
    s.n <= 1 << 30
}

/// [`permute`] of each lane's `i` with the lane's seed `hi:lo`.
#[inline(always)]
fn permute_lanes<L: Lanes>(i: I<L>, n: u32, lo: I<L>, hi: I<L>) -> I<L> {
    if n <= 1 {
        return I::<L>::splat(0);
    }
    let bits = 32 - (n - 1).leading_zeros();
    let mask = I::<L>::splat((u64::MAX >> (64 - bits)) as u32 as i32);
    let shift = bits.div_ceil(2).max(1);
    let keys = [lo, lo.shr_logical(21) | hi << 11];
    let muls = keys.map(|k| (I::<L>::splat(0x9e37_79b1_u32 as i32) ^ k << 1) | I::<L>::splat(1));
    let scramble = |mut x: I<L>| {
        for r in 0..2 {
            x = (x ^ keys[r]) & mask;
            x = x.wrapping_mul(muls[r]) & mask;
            if shift < bits {
                x = x ^ x.shr_logical(shift as i32);
            }
        }
        x
    };
    let n = I::<L>::splat(n as i32);
    let mut x = scramble(i);
    loop {
        let over = !x.lt(n);
        if !over.any() {
            return x;
        }
        x = I::<L>::select(over, scramble(x), x);
    }
}

/// [`mix32`] in lanes.
#[inline(always)]
fn mix32_lanes<L: Lanes>(mut n: I<L>) -> I<L> {
    let k = |c: u32| I::<L>::splat(c as i32);
    n = n ^ k(0xe6fe_3beb);
    n = n ^ n.shr_logical(16);
    n = n.wrapping_mul(k(0x7feb_352d));
    n = n ^ n.shr_logical(15);
    n = n.wrapping_mul(k(0x846c_a68b));
    n ^ n.shr_logical(16)
}

/// Each lane's 32 bits as an unsigned integer, exactly.
#[inline(always)]
fn to_f64<L: Lanes>(u: I<L>) -> D<L> {
    let half = |x: I<L>| L::widen(F::<L>::from_int(x));
    half(u.shr_logical(16)) * D::<L>::splat(65_536.0) + half(u & I::<L>::splat(0xffff))
}

/// Each lane's floor, for lanes in [0, 2³¹), exactly.
#[inline(always)]
fn to_int<L: Lanes>(x: D<L>) -> I<L> {
    let x = x.floor();
    let hi = (x * D::<L>::splat(1.0 / 65_536.0)).floor();
    let lo = x - hi * D::<L>::splat(65_536.0);
    let int = |v: D<L>| L::narrow(v).to_int_exact();
    int(hi) << 16 | int(lo)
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
