//! Eight `f64` lanes as two `f64x4` halves: one `ymm` register each with AVX. (An AVX-512
//! `f64x8` issues on fewer ports of the cores this runs on, and is no faster.)

use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign,
};

use wide::{f32x8, f64x4};

use super::real::{Mask, Real};

/// Eight `f64` lanes: lanes 0–3 in `lo`, 4–7 in `hi`.
#[derive(Clone, Copy, Debug, Default)]
pub struct F64x8 {
    lo: f64x4,
    hi: f64x4,
}

impl F64x8 {
    #[inline(always)]
    fn map(self, f: impl Fn(f64x4) -> f64x4) -> F64x8 {
        F64x8 {
            lo: f(self.lo),
            hi: f(self.hi),
        }
    }

    #[inline(always)]
    fn zip(self, o: F64x8, f: impl Fn(f64x4, f64x4) -> f64x4) -> F64x8 {
        F64x8 {
            lo: f(self.lo, o.lo),
            hi: f(self.hi, o.hi),
        }
    }

    /// Lanes 0–3 from `lo`, 4–7 from `hi`.
    #[inline(always)]
    pub fn from_halves(lo: f64x4, hi: f64x4) -> F64x8 {
        F64x8 { lo, hi }
    }

    /// Lanes 0–3, then 4–7.
    #[inline(always)]
    pub fn halves(self) -> [f64x4; 2] {
        [self.lo, self.hi]
    }

    /// Every lane of `x`, exactly.
    #[inline(always)]
    pub fn widen(x: f32x8) -> F64x8 {
        let a = x.to_array();
        F64x8 {
            lo: f64x4::new(std::array::from_fn(|l| a[l] as f64)),
            hi: f64x4::new(std::array::from_fn(|l| a[l + 4] as f64)),
        }
    }

    /// Every lane rounded to the nearest f32.
    #[inline(always)]
    pub fn narrow(self) -> f32x8 {
        let (a, b) = (self.lo.to_array(), self.hi.to_array());
        f32x8::new(std::array::from_fn(|l| {
            if l < 4 { a[l] as f32 } else { b[l - 4] as f32 }
        }))
    }

    /// A mask with lane `l` set where bit `l` of `bits` is.
    #[inline(always)]
    pub fn mask_from_bits(bits: u32) -> F64x8 {
        let lane = |l: usize| {
            if bits & (1 << l) != 0 {
                f64::from_bits(u64::MAX)
            } else {
                0.0
            }
        };
        F64x8 {
            lo: f64x4::new(std::array::from_fn(lane)),
            hi: f64x4::new(std::array::from_fn(|l| lane(l + 4))),
        }
    }

    #[inline(always)]
    pub fn to_bitmask(self) -> u32 {
        self.lo.to_bitmask() | self.hi.to_bitmask() << 4
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $f(self, o: F64x8) -> F64x8 {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $atr for F64x8 {
            #[inline(always)]
            fn $af(&mut self, o: F64x8) {
                *self = *self $op o;
            }
        }
    };
}

binary!(Add, add, AddAssign, add_assign, +);
binary!(Sub, sub, SubAssign, sub_assign, -);
binary!(Mul, mul, MulAssign, mul_assign, *);
binary!(Div, div, DivAssign, div_assign, /);

impl Neg for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn neg(self) -> F64x8 {
        self.map(|a| -a)
    }
}

macro_rules! bitwise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $f(self, o: F64x8) -> F64x8 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}

bitwise!(BitAnd, bitand, &);
bitwise!(BitOr, bitor, |);
bitwise!(BitXor, bitxor, ^);

impl Not for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn not(self) -> F64x8 {
        self.map(|a| !a)
    }
}

impl Mask for F64x8 {
    #[inline(always)]
    fn from_bool(b: bool) -> F64x8 {
        F64x8::mask_from_bits(if b { 0xff } else { 0 })
    }

    #[inline(always)]
    fn any(self) -> bool {
        self.to_bitmask() != 0
    }

    #[inline(always)]
    fn all(self) -> bool {
        self.to_bitmask() == 0xff
    }

    #[inline(always)]
    fn bitmask(self) -> u32 {
        self.to_bitmask()
    }

    #[inline(always)]
    fn from_bitmask(bits: u32) -> F64x8 {
        F64x8::mask_from_bits(bits)
    }
}

impl Real for F64x8 {
    type Elem = f64;
    type Mask = F64x8;

    #[inline(always)]
    fn splat(x: f64) -> F64x8 {
        F64x8 {
            lo: f64x4::splat(x),
            hi: f64x4::splat(x),
        }
    }

    #[inline(always)]
    fn one() -> F64x8 {
        F64x8::splat(1.0)
    }

    #[inline(always)]
    fn sign_negative(self) -> F64x8 {
        self.map(f64x4::is_sign_negative)
    }

    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F64x8 {
        let lo = f64x4::new(std::array::from_fn(&mut f));
        let hi = f64x4::new(std::array::from_fn(|l| f(l + 4)));
        F64x8 { lo, hi }
    }

    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        if l < 4 {
            self.lo.as_array()[l]
        } else {
            self.hi.as_array()[l - 4]
        }
    }

    #[inline(always)]
    fn sqrt(self) -> F64x8 {
        self.map(f64x4::sqrt)
    }

    #[inline(always)]
    fn abs(self) -> F64x8 {
        self.map(f64x4::abs)
    }

    #[inline(always)]
    fn min(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_lt(b).select(a, b))
    }

    #[inline(always)]
    fn max(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_gt(b).select(a, b))
    }

    #[inline(always)]
    fn floor(self) -> F64x8 {
        self.map(f64x4::floor)
    }

    #[inline(always)]
    fn round_ties_even(self) -> F64x8 {
        self.map(f64x4::round_ties_even)
    }

    #[inline(always)]
    fn mul_add(self, a: F64x8, b: F64x8) -> F64x8 {
        self * a + b
    }

    #[inline(always)]
    fn mul_neg_add(self, a: F64x8, b: F64x8) -> F64x8 {
        b - self * a
    }

    #[inline(always)]
    fn lt(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_lt(b))
    }

    #[inline(always)]
    fn le(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_le(b))
    }

    #[inline(always)]
    fn gt(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_gt(b))
    }

    #[inline(always)]
    fn ge(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_ge(b))
    }

    #[inline(always)]
    fn eq(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_eq(b))
    }

    #[inline(always)]
    fn ne(self, o: F64x8) -> F64x8 {
        self.zip(o, |a, b| a.simd_ne(b))
    }

    #[inline(always)]
    fn is_finite(self) -> F64x8 {
        self.map(f64x4::is_finite)
    }

    #[inline(always)]
    fn select(m: F64x8, a: F64x8, b: F64x8) -> F64x8 {
        F64x8 {
            lo: m.lo.select(a.lo, b.lo),
            hi: m.hi.select(a.hi, b.hi),
        }
    }
}
