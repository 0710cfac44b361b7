//! The lane traits and their one-lane and eight-lane implementations.
//!
//! Every operation is defined to give, lane for lane, what its scalar form gives: `min`
//! and `max` return the second operand unless the first is strictly smaller (larger), as
//! `minps`/`maxps` do (so a NaN first operand yields the second); `mul_add` is fused
//! exactly when the build enables FMA, like `wide`'s.

use std::fmt::Debug;
use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Shl, Shr, Sub,
    SubAssign,
};

use neumann_kernels::math::FUSED_MUL_ADD;
use wide::{f32x8, i8x32, i16x16, i32x8, u32x8};

/// A lane mask: one flag per lane (a `bool` at width 1, all bits of a lane at width 8).
pub trait Mask:
    Copy
    + Debug
    + Default
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
{
    /// Every lane `b`.
    fn from_bool(b: bool) -> Self;
    /// Whether some lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Bit `l` for lane `l`.
    fn bitmask(self) -> u32;
    /// Lane `l` set where bit `l` is.
    fn from_bitmask(bits: u32) -> Self;
    /// Whether lane `l` is set.
    #[inline(always)]
    fn is_set(self, l: usize) -> bool {
        self.bitmask() & (1 << l) != 0
    }
}

/// Floating-point lanes.
pub trait Real:
    Copy
    + Debug
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    type Elem: Copy + Debug;
    type Mask: Mask;

    fn splat(x: Self::Elem) -> Self;
    fn from_fn(f: impl FnMut(usize) -> Self::Elem) -> Self;
    fn lane(self, l: usize) -> Self::Elem;

    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `self` where it is strictly smaller, else `o`.
    fn min(self, o: Self) -> Self;
    /// `self` where it is strictly larger, else `o`.
    fn max(self, o: Self) -> Self;
    fn floor(self) -> Self;
    fn round_ties_even(self) -> Self;
    /// `self * a + b`, fused exactly when the build enables FMA.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `b - self * a`, fused exactly when the build enables FMA.
    fn mul_neg_add(self, a: Self, b: Self) -> Self;

    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn ne(self, o: Self) -> Self::Mask;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> Self::Mask;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    #[inline(always)]
    fn zero() -> Self {
        Self::default()
    }

    fn one() -> Self;
    /// Lanes whose sign bit is set (-0.0 and negative NaNs included).
    fn sign_negative(self) -> Self::Mask;

    /// Zero where `m` is clear.
    #[inline(always)]
    fn masked(self, m: Self::Mask) -> Self {
        Self::select(m, self, Self::zero())
    }
}

/// `f32` lanes taken apart bit by bit (for the transcendental functions).
pub trait Bits: Real<Elem = f32> {
    type Int: Int<Mask = Self::Mask>;
    /// The bits of each lane.
    fn to_bits(self) -> Self::Int;
    fn from_bits(b: Self::Int) -> Self;
    /// Each lane, integral and below 2³¹ in magnitude, as an integer.
    fn to_int_exact(self) -> Self::Int;
    /// Each integer lane, below 2²⁴ in magnitude, exactly.
    fn from_int(i: Self::Int) -> Self;
}

/// `i32` lanes.
pub trait Int:
    Copy
    + Debug
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Shl<i32, Output = Self>
    + Shr<i32, Output = Self>
{
    type Mask: Mask;
    fn splat(x: i32) -> Self;
    fn from_fn(f: impl FnMut(usize) -> i32) -> Self;
    fn lane(self, l: usize) -> i32;
    fn eq(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// The lanes as 32-bit words, for hashing: wrapping sum and product, a logical
    /// shift right, the bits in reverse order.
    fn wrapping_add(self, o: Self) -> Self;
    fn wrapping_mul(self, o: Self) -> Self;
    fn shr_logical(self, k: i32) -> Self;
    fn reverse_bits(self) -> Self;
}

// ---- one lane ---------------------------------------------------------------------------

impl Mask for bool {
    #[inline(always)]
    fn from_bool(b: bool) -> bool {
        b
    }

    #[inline(always)]
    fn any(self) -> bool {
        self
    }

    #[inline(always)]
    fn all(self) -> bool {
        self
    }

    #[inline(always)]
    fn bitmask(self) -> u32 {
        self as u32
    }

    #[inline(always)]
    fn from_bitmask(bits: u32) -> bool {
        bits & 1 != 0
    }
}

/// The scalar definitions of the operations whose lane forms differ from `std`'s.
macro_rules! scalar_real {
    ($t:ty, $fused:expr) => {
        impl Real for $t {
            type Elem = $t;
            type Mask = bool;

            #[inline(always)]
            fn splat(x: $t) -> $t {
                x
            }

            #[inline(always)]
            fn one() -> $t {
                1.0
            }

            #[inline(always)]
            fn sign_negative(self) -> bool {
                <$t>::is_sign_negative(self)
            }

            #[inline(always)]
            fn from_fn(mut f: impl FnMut(usize) -> $t) -> $t {
                f(0)
            }

            #[inline(always)]
            fn lane(self, _: usize) -> $t {
                self
            }

            #[inline(always)]
            fn sqrt(self) -> $t {
                <$t>::sqrt(self)
            }

            #[inline(always)]
            fn abs(self) -> $t {
                <$t>::abs(self)
            }

            #[inline(always)]
            fn min(self, o: $t) -> $t {
                if self < o { self } else { o }
            }

            #[inline(always)]
            fn max(self, o: $t) -> $t {
                if self > o { self } else { o }
            }

            #[inline(always)]
            fn floor(self) -> $t {
                <$t>::floor(self)
            }

            #[inline(always)]
            fn round_ties_even(self) -> $t {
                <$t>::round_ties_even(self)
            }

            #[inline(always)]
            fn mul_add(self, a: $t, b: $t) -> $t {
                if $fused {
                    <$t>::mul_add(self, a, b)
                } else {
                    self * a + b
                }
            }

            #[inline(always)]
            fn mul_neg_add(self, a: $t, b: $t) -> $t {
                if $fused {
                    <$t>::mul_add(-self, a, b)
                } else {
                    b - self * a
                }
            }

            #[inline(always)]
            fn lt(self, o: $t) -> bool {
                self < o
            }

            #[inline(always)]
            fn le(self, o: $t) -> bool {
                self <= o
            }

            #[inline(always)]
            fn gt(self, o: $t) -> bool {
                self > o
            }

            #[inline(always)]
            fn ge(self, o: $t) -> bool {
                self >= o
            }

            #[inline(always)]
            fn eq(self, o: $t) -> bool {
                self == o
            }

            #[inline(always)]
            fn ne(self, o: $t) -> bool {
                self != o
            }

            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }

            #[inline(always)]
            fn select(m: bool, a: $t, b: $t) -> $t {
                if m { a } else { b }
            }
        }
    };
}

scalar_real!(f32, FUSED_MUL_ADD);
// f64 lanes are only used in plain arithmetic: no fused operations.
scalar_real!(f64, false);

impl Bits for f32 {
    type Int = i32;

    #[inline(always)]
    fn to_bits(self) -> i32 {
        f32::to_bits(self) as i32
    }

    #[inline(always)]
    fn from_bits(b: i32) -> f32 {
        f32::from_bits(b as u32)
    }

    #[inline(always)]
    fn to_int_exact(self) -> i32 {
        self as i32
    }

    #[inline(always)]
    fn from_int(i: i32) -> f32 {
        i as f32
    }
}

impl Int for i32 {
    type Mask = bool;

    #[inline(always)]
    fn splat(x: i32) -> i32 {
        x
    }

    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> i32) -> i32 {
        f(0)
    }

    #[inline(always)]
    fn lane(self, _: usize) -> i32 {
        self
    }

    #[inline(always)]
    fn eq(self, o: i32) -> bool {
        self == o
    }

    #[inline(always)]
    fn lt(self, o: i32) -> bool {
        self < o
    }

    #[inline(always)]
    fn gt(self, o: i32) -> bool {
        self > o
    }

    #[inline(always)]
    fn select(m: bool, a: i32, b: i32) -> i32 {
        if m { a } else { b }
    }

    #[inline(always)]
    fn wrapping_add(self, o: i32) -> i32 {
        i32::wrapping_add(self, o)
    }

    #[inline(always)]
    fn wrapping_mul(self, o: i32) -> i32 {
        i32::wrapping_mul(self, o)
    }

    #[inline(always)]
    fn shr_logical(self, k: i32) -> i32 {
        ((self as u32) >> k) as i32
    }

    #[inline(always)]
    fn reverse_bits(self) -> i32 {
        i32::reverse_bits(self)
    }
}

// ---- eight lanes ------------------------------------------------------------------------

impl Mask for f32x8 {
    #[inline(always)]
    fn from_bool(b: bool) -> f32x8 {
        f32x8::splat(if b { f32::from_bits(u32::MAX) } else { 0.0 })
    }

    #[inline(always)]
    fn any(self) -> bool {
        f32x8::any(self)
    }

    #[inline(always)]
    fn all(self) -> bool {
        f32x8::all(self)
    }

    #[inline(always)]
    fn bitmask(self) -> u32 {
        self.to_bitmask()
    }

    #[inline(always)]
    fn from_bitmask(bits: u32) -> f32x8 {
        let lane = |l: u32| {
            if bits & (1 << l) != 0 {
                f32::from_bits(u32::MAX)
            } else {
                0.0
            }
        };
        f32x8::new(std::array::from_fn(|l| lane(l as u32)))
    }
}

impl Real for f32x8 {
    type Elem = f32;
    type Mask = f32x8;

    #[inline(always)]
    fn splat(x: f32) -> f32x8 {
        f32x8::splat(x)
    }

    #[inline(always)]
    fn one() -> f32x8 {
        f32x8::ONE
    }

    #[inline(always)]
    fn sign_negative(self) -> f32x8 {
        self.is_sign_negative()
    }

    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f32) -> f32x8 {
        f32x8::new(std::array::from_fn(f))
    }

    #[inline(always)]
    fn lane(self, l: usize) -> f32 {
        self.as_array()[l]
    }

    #[inline(always)]
    fn sqrt(self) -> f32x8 {
        f32x8::sqrt(self)
    }

    #[inline(always)]
    fn abs(self) -> f32x8 {
        f32x8::abs(self)
    }

    #[inline(always)]
    fn min(self, o: f32x8) -> f32x8 {
        self.simd_lt(o).select(self, o)
    }

    #[inline(always)]
    fn max(self, o: f32x8) -> f32x8 {
        self.simd_gt(o).select(self, o)
    }

    #[inline(always)]
    fn floor(self) -> f32x8 {
        f32x8::floor(self)
    }

    #[inline(always)]
    fn round_ties_even(self) -> f32x8 {
        f32x8::round_ties_even(self)
    }

    #[inline(always)]
    fn mul_add(self, a: f32x8, b: f32x8) -> f32x8 {
        f32x8::mul_add(self, a, b)
    }

    #[inline(always)]
    fn mul_neg_add(self, a: f32x8, b: f32x8) -> f32x8 {
        f32x8::mul_neg_add(self, a, b)
    }

    #[inline(always)]
    fn lt(self, o: f32x8) -> f32x8 {
        self.simd_lt(o)
    }

    #[inline(always)]
    fn le(self, o: f32x8) -> f32x8 {
        self.simd_le(o)
    }

    #[inline(always)]
    fn gt(self, o: f32x8) -> f32x8 {
        self.simd_gt(o)
    }

    #[inline(always)]
    fn ge(self, o: f32x8) -> f32x8 {
        self.simd_ge(o)
    }

    #[inline(always)]
    fn eq(self, o: f32x8) -> f32x8 {
        self.simd_eq(o)
    }

    #[inline(always)]
    fn ne(self, o: f32x8) -> f32x8 {
        self.simd_ne(o)
    }

    #[inline(always)]
    fn is_finite(self) -> f32x8 {
        f32x8::is_finite(self)
    }

    #[inline(always)]
    fn select(m: f32x8, a: f32x8, b: f32x8) -> f32x8 {
        m.select(a, b)
    }
}

impl Bits for f32x8 {
    type Int = i32x8;

    #[inline(always)]
    fn to_bits(self) -> i32x8 {
        wide::bytemuck::cast(self)
    }

    #[inline(always)]
    fn from_bits(b: i32x8) -> f32x8 {
        wide::bytemuck::cast(b)
    }

    #[inline(always)]
    fn to_int_exact(self) -> i32x8 {
        self.trunc_int()
    }

    #[inline(always)]
    fn from_int(i: i32x8) -> f32x8 {
        f32x8::from_i32x8(i)
    }
}

impl Int for i32x8 {
    type Mask = f32x8;

    #[inline(always)]
    fn splat(x: i32) -> i32x8 {
        i32x8::splat(x)
    }

    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> i32) -> i32x8 {
        i32x8::new(std::array::from_fn(f))
    }

    #[inline(always)]
    fn lane(self, l: usize) -> i32 {
        self.as_array()[l]
    }

    #[inline(always)]
    fn eq(self, o: i32x8) -> f32x8 {
        wide::bytemuck::cast(self.simd_eq(o))
    }

    #[inline(always)]
    fn lt(self, o: i32x8) -> f32x8 {
        wide::bytemuck::cast(self.simd_lt(o))
    }

    #[inline(always)]
    fn gt(self, o: i32x8) -> f32x8 {
        wide::bytemuck::cast(self.simd_gt(o))
    }

    #[inline(always)]
    fn select(m: f32x8, a: i32x8, b: i32x8) -> i32x8 {
        let m: i32x8 = wide::bytemuck::cast(m);
        m.select(a, b)
    }

    #[inline(always)]
    fn wrapping_add(self, o: i32x8) -> i32x8 {
        self + o
    }

    #[inline(always)]
    fn wrapping_mul(self, o: i32x8) -> i32x8 {
        self * o
    }

    #[inline(always)]
    fn shr_logical(self, k: i32) -> i32x8 {
        let u: u32x8 = wide::bytemuck::cast(self);
        wide::bytemuck::cast(u >> k as u32)
    }

    /// Byte order reversed in each lane by a byte shuffle, then each byte's nibbles
    /// reversed through two 16-entry tables.
    #[inline(always)]
    fn reverse_bits(self) -> i32x8 {
        const fn rev4(n: i8) -> i8 {
            ((n & 1) << 3) | ((n & 2) << 1) | ((n & 4) >> 1) | ((n & 8) >> 3)
        }
        const HALF: [i8; 16] = {
            let mut t = [0i8; 16];
            let mut k = 0;
            while k < 16 {
                t[k] = (4 * (k / 4) + 3 - k % 4) as i8;
                k += 1;
            }
            t
        };
        let table = |shift: u32| {
            i8x32::new(std::array::from_fn(|k| {
                ((rev4((k % 16) as i8) as u8) << shift) as i8
            }))
        };
        let order = i8x32::new(std::array::from_fn(|k| HALF[k % 16]));
        let b: i8x32 = wide::bytemuck::cast(self);
        let b = b.swizzle_half(order);
        let nibble = i8x32::splat(0x0f);
        let lo = b & nibble;
        let hi16: i16x16 = wide::bytemuck::cast(b);
        let hi: i8x32 = wide::bytemuck::cast(hi16 >> 4);
        let hi = hi & nibble;
        let r = table(4).swizzle_half(lo) | table(0).swizzle_half(hi);
        wide::bytemuck::cast(r)
    }
}
