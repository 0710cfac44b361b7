//! The stratified sampler: each dimension's `n` samples of a pixel fall one into each of `n`
//! equal strata, jittered uniformly inside; a 2-D pair's fall one into each cell of an
//! `nx × ny = n` grid. Which sample takes which stratum is a permutation drawn per pixel
//! and dimension, so dimensions are not correlated with each other. Written over the lane
//! width: the permutation is walked for all lanes at once, the jitter computed in f64
//! lanes.

use super::{ONE_MINUS_EPSILON, hash};
use crate::lanes::{Bits, D, F, I, Int, Lanes, M, Mask, Real};

/// The most strata a dimension is cut into (more than the scene format's 2²⁴ samples
/// per pixel): it keeps the integers of [`values`] below 2³¹.
const MAX_STRATA: u32 = 1 << 30;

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
    /// The strata of `n` samples (`n` clamped to 1 … [`MAX_STRATA`]).
    pub fn new(n: u32) -> Strata {
        let n = n.clamp(1, MAX_STRATA);
        let nx = (1..=n.isqrt())
            .rev()
            .find(|&d| n.is_multiple_of(d))
            .unwrap_or(1);
        let inv = [1.0 / n as f64, 1.0 / nx as f64, nx as f64 / n as f64];
        Strata { n, nx, inv }
    }
}

/// Where each lane's number lies: dimension `dim` (a pair's first dimension, for a pair)
/// of sample `index`, in the pixel of scrambling key `key`.
#[derive(Clone, Copy, Debug)]
pub(super) struct LanePoint<L: Lanes> {
    pub key: I<L>,
    pub index: I<L>,
    pub dim: I<L>,
    pub pair: bool,
}

/// Each lane's number (and, for `both`, its pair's second), in the lanes of `m` (the
/// other lanes' are meaningless). Sample indices past `n` start new sets of `n` strata,
/// each shuffled independently. Integers pass to and from f64 as 16-bit halves, which
/// f32 holds exactly.
#[inline]
pub(super) fn values<L: Lanes>(p: LanePoint<L>, s: Strata, both: bool, m: M<L>) -> [F<L>; 2] {
    let index = I::<L>::select(m, p.index, I::<L>::splat(0));
    // Each lane's set of strata, its sample's place in it, and the set's hash.
    let (mut k, mut h) = ([0u32; 8], [0u64; 8]);
    for l in 0..L::N {
        let i = index.lane(l) as u32;
        let (set, place) = match i < s.n {
            true => (0, i),
            false => (i / s.n, i % s.n),
        };
        k[l] = place;
        h[l] = hash(p.key.lane(l) as u32, p.dim.lane(l) as u32, set as u64);
    }
    let lo = I::<L>::from_fn(|l| h[l] as u32 as i32);
    let hi = I::<L>::from_fn(|l| (h[l] >> 32) as u32 as i32);
    let stratum = permute::<L>(I::<L>::from_fn(|l| k[l] as i32), s.n, [lo, hi]);
    let salt = hi ^ index.wrapping_mul(I::<L>::splat(0x9e37_79b9_u32 as i32));
    let jittered = |cell: I<L>, inv: f64, c: i32| {
        let jitter =
            to_f64::<L>(mix32::<L>(salt ^ I::<L>::splat(c))) * D::<L>::splat(1.0 / 4_294_967_296.0);
        L::narrow((to_f64::<L>(cell) + jitter) * D::<L>::splat(inv))
            .min(F::<L>::splat(ONE_MINUS_EPSILON))
    };
    if !p.pair {
        return [jittered(stratum, s.inv[0], 0), F::<L>::zero()];
    }
    // The grid's row, exactly: the f64 quotient is within 2^-23 of (stratum + ½) / nx,
    // which lies at least 2^-16 from an integer (stratum < 2^30, nx ≤ 2^15).
    let row = to_int::<L>((to_f64::<L>(stratum) + D::<L>::splat(0.5)) * D::<L>::splat(s.inv[1]));
    let second = match both {
        true => jittered(row, s.inv[2], 1),
        false => F::<L>::zero(),
    };
    let col = stratum - row * I::<L>::splat(s.nx as i32);
    [jittered(col, s.inv[1], 0), second]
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

/// A 32-bit mix (Burley's hash), in each lane.
#[inline(always)]
fn mix32<L: Lanes>(mut n: I<L>) -> I<L> {
    let k = |c: u32| I::<L>::splat(c as i32);
    n = n ^ k(0xe6fe_3beb);
    n = n ^ n.shr_logical(16);
    n = n.wrapping_mul(k(0x7feb_352d));
    n = n ^ n.shr_logical(15);
    n = n.wrapping_mul(k(0x846c_a68b));
    n ^ n.shr_logical(16)
}

/// Element `i` of a permutation of `0..n` drawn by each lane's 64-bit seed (its low and
/// high words): a bijection of the `k`-bit numbers (`2^k ≥ n`), walked along its cycle
/// until it lands below `n` (which it must, since `i < n` lies on the same cycle). All
/// lanes step together, each until its own walk ends.
pub(super) fn permute<L: Lanes>(i: I<L>, n: u32, seed: [I<L>; 2]) -> I<L> {
    if n <= 1 {
        return I::<L>::splat(0);
    }
    let bits = 32 - (n - 1).leading_zeros();
    let mask = I::<L>::splat((u64::MAX >> (64 - bits)) as u32 as i32);
    let shift = bits.div_ceil(2).max(1);
    // The rounds' keys: the seed's bits 0–31 and 21–52.
    let [lo, hi] = seed;
    let keys = [lo, lo.shr_logical(21) | hi << 11];
    let muls = keys.map(|k| (I::<L>::splat(0x9e37_79b1_u32 as i32) ^ k << 1) | I::<L>::splat(1));
    // A bijection of the `bits`-bit numbers: rounds of xor with a key, multiplication by
    // an odd number, and an xor-shift to the right, each invertible modulo `2^bits`.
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
