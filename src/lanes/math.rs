//! Transcendental functions of `f32` lanes, written over the lane traits so that both
//! widths round identically: polynomial approximations after Agner Fog's vector class
//! library (as `wide` implements them), over the domains shading needs. Accurate to a few
//! ulp there (tested against `std`).

// The coefficients are written as published, with more digits than an f32 keeps.
#![allow(clippy::excessive_precision)]

use super::real::{Bits, Int, Mask, Real};

#[inline(always)]
fn c<F: Real<Elem = f32>>(x: f32) -> F {
    F::splat(x)
}

/// `x2·x2·c2 + x2·c1 + c0`, evaluated as `wide`'s `polynomial_2!`.
#[inline(always)]
fn poly2<F: Real<Elem = f32>>(x: F, c0: f32, c1: f32, c2: f32) -> F {
    let x2 = x * x;
    x2.mul_add(c(c2), x.mul_add(c(c1), c(c0)))
}

/// `c3 x³ + c2 x² + c1 x + c0`, evaluated as `wide`'s `polynomial_3!`.
#[inline(always)]
fn poly3<F: Real<Elem = f32>>(x: F, c0: f32, c1: f32, c2: f32, c3: f32) -> F {
    let x2 = x * x;
    c::<F>(c3)
        .mul_add(x, c(c2))
        .mul_add(x2, c::<F>(c1).mul_add(x, c(c0)))
}

/// `(sin x, cos x)`, exactly as `wide`'s `f32x4::sin_cos` computes them (NaN for a
/// non-finite `x`).
#[inline(always)]
pub fn sin_cos<F: Bits>(x: F) -> (F, F) {
    const DP1: f32 = 0.78515625 * 2.0;
    const DP2: f32 = 2.4187564849853515625E-4 * 2.0;
    const DP3: f32 = 3.77489497744594108E-8 * 2.0;
    let xa = x.abs();
    // The quadrant, and the argument reduced into it.
    let y = (xa * c(2.0 / std::f32::consts::PI)).round_ties_even();
    let q = y.to_int_exact();
    let r = y.mul_neg_add(c(DP3), y.mul_neg_add(c(DP2), y.mul_neg_add(c(DP1), xa)));
    let r2 = r * r;
    let mut s = poly2(r2, -1.6666654611E-1, 8.3321608736E-3, -1.9515295891E-4) * (r * r2) + r;
    let mut co = poly2(
        r2,
        4.166664568298827E-2,
        -1.388731625493765E-3,
        2.443315711809948E-5,
    ) * (r2 * r2)
        + c::<F>(0.5).mul_neg_add(r2, F::one());
    let one = F::Int::splat(1);
    let swap = !(q & one).eq(F::Int::splat(0));
    let overflow = q.gt(F::Int::splat(0x2000000)) & xa.is_finite();
    s = F::select(overflow, F::zero(), s);
    co = F::select(overflow, F::one(), co);
    let sin = F::select(swap, co, s);
    // The sign of sin: the quadrant's, flipped for negative x.
    let sign_sin = ((q << 30) ^ x.to_bits()) & F::Int::splat(i32::MIN);
    let sin = F::from_bits(sin.to_bits() ^ sign_sin);
    let cos = F::select(swap, s, co);
    let sign_cos = ((q + one) & F::Int::splat(2)) << 30;
    let cos = F::from_bits(cos.to_bits() ^ sign_cos);
    let finite = x.is_finite();
    let nan = c(f32::NAN);
    (F::select(finite, sin, nan), F::select(finite, cos, nan))
}

/// `e^x` for `x <= 0` (0 below about -87.3, where the result would be subnormal).
#[inline(always)]
pub fn exp_neg<F: Bits>(x: F) -> F {
    const LN2_HI: f32 = 0.693359375;
    const LN2_LO: f32 = -2.12194440e-4;
    let r = (x * c(std::f32::consts::LOG2_E)).round_ties_even();
    let under = x.lt(c(-87.33));
    let r = F::select(under, F::zero(), r);
    let t = r.mul_neg_add(c(LN2_HI), x);
    let t = r.mul_neg_add(c(LN2_LO), t);
    let p = poly5(
        t,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
    );
    let z = p.mul_add(t * t, t) + F::one();
    // 2^r from the exponent bits (-126 <= r <= 0 here).
    let scale = F::from_bits((r.to_int_exact() + F::Int::splat(127)) << 23);
    F::select(under, F::zero(), z * scale)
}

/// The polynomial of `exp`, evaluated as `wide`'s `polynomial_5!`.
#[inline(always)]
fn poly5<F: Real<Elem = f32>>(x: F, c0: f32, c1: f32, c2: f32, c3: f32, c4: f32, c5: f32) -> F {
    let x2 = x * x;
    let x4 = x2 * x2;
    c::<F>(c3).mul_add(x, c(c2)).mul_add(
        x2,
        c::<F>(c5)
            .mul_add(x, c(c4))
            .mul_add(x4, c::<F>(c1).mul_add(x, c(c0))),
    )
}

/// `ln x` for normal positive `x`.
#[inline(always)]
pub fn ln<F: Bits>(x: F) -> F {
    const LN2_HI: f32 = 0.693359375;
    const LN2_LO: f32 = -2.12194440e-4;
    // x = m 2^e with m in [0.5, 1), then moved to [√½, √2).
    let bits = x.to_bits();
    let e = (bits >> 23) & F::Int::splat(0xff);
    let m = F::from_bits((bits & F::Int::splat(0x007f_ffff)) | F::Int::splat(0x3f00_0000));
    let e = F::from_int(e - F::Int::splat(126));
    let big = m.gt(c(std::f32::consts::SQRT_2 * 0.5));
    let m = F::select(big, m, m + m);
    let e = F::select(big, e, e - F::one());
    let t = m - F::one();
    let p = poly8(
        t,
        [
            3.3333331174E-1,
            -2.4999993993E-1,
            2.0000714765E-1,
            -1.6668057665E-1,
            1.4249322787E-1,
            -1.2420140846E-1,
            1.1676998740E-1,
            -1.1514610310E-1,
            7.0376836292E-2,
        ],
    );
    let t2 = t * t;
    let res = t2 * t * p;
    let res = e.mul_add(c(LN2_LO), res);
    let res = res + t2.mul_neg_add(c(0.5), t);
    e.mul_add(c(LN2_HI), res)
}

/// The polynomial `Σ k[i] xⁱ` of `ln`, evaluated as `wide`'s `polynomial_8!`.
#[inline(always)]
fn poly8<F: Real<Elem = f32>>(x: F, k: [f32; 9]) -> F {
    let [c0, c1, c2, c3, c4, c5, c6, c7, c8] = k;
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    x4.mul_add(
        x2.mul_add(c::<F>(c7).mul_add(x, c(c6)), x.mul_add(c(c5), c(c4))),
        x8.mul_add(
            c(c8),
            x2.mul_add(x.mul_add(c(c3), c(c2)), x.mul_add(c(c1), c(c0))),
        ),
    )
}

/// `ln(1 + x)` for `x` in (-1, 0], accurate for small `x`: `x · ln(u) / (u - 1)` with
/// `u = 1 + x`, which cancels the rounding of `u`.
#[inline(always)]
pub fn ln_1p<F: Bits>(x: F) -> F {
    let u = x + F::one();
    let same = u.eq(F::one());
    // ln is only called where it is defined; lanes with u = 1 take x itself.
    let safe = F::select(same, c(0.5), u);
    F::select(same, x, x * (ln(safe) / (safe - F::one())))
}

/// `atan2(y, x)` for `y >= 0`: the angle in [0, π] of the point (x, y).
#[inline(always)]
pub fn atan2_pos<F: Bits>(y: F, x: F) -> F {
    let (x1, y1) = (x.abs(), y.abs());
    let swap = y1.gt(x1);
    let (x2, y2) = (F::select(swap, y1, x1), F::select(swap, x1, y1));
    let t = y2 / x2;
    let not_small = t.ge(c(std::f32::consts::SQRT_2 - 1.0));
    let a = F::select(not_small, t - F::one(), t);
    let b = F::select(not_small, t + F::one(), F::one());
    let s = F::select(not_small, c(std::f32::consts::FRAC_PI_4), F::zero());
    let z = a / b;
    let zz = z * z;
    let re = poly3(
        zz,
        -3.33329491539E-1,
        1.99777106478E-1,
        -1.38776856032E-1,
        8.05374449538E-2,
    );
    let mut re = re.mul_add(zz * z, z) + s;
    re = F::select(swap, c::<F>(std::f32::consts::FRAC_PI_2) - re, re);
    re = F::select((x.eq(F::zero())) & y.eq(F::zero()), F::zero(), re);
    F::select(x.sign_negative(), c::<F>(std::f32::consts::PI) - re, re)
}

/// Whether every lane of `m` is clear.
#[inline(always)]
pub fn none<M: Mask>(m: M) -> bool {
    !m.any()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Real;
    use wide::f32x8;

    /// Evaluates `f8` on eight lanes and `f1` on each, and checks they agree bit for bit.
    fn same(xs: &[f32], f8: impl Fn(f32x8) -> f32x8, f1: impl Fn(f32) -> f32) {
        for chunk in xs.chunks(8) {
            let v = f32x8::from_fn(|l| chunk[l % chunk.len()]);
            let got = f8(v);
            for (l, &x) in chunk.iter().enumerate() {
                assert_eq!(got.lane(l).to_bits(), f1(x).to_bits(), "x = {x}");
            }
        }
    }

    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    fn grid(lo: f32, hi: f32, n: usize) -> Vec<f32> {
        (0..=n)
            .map(|i| lo + (hi - lo) * i as f32 / n as f32)
            .collect()
    }

    #[test]
    fn sin_cos_is_wides_and_accurate() {
        let xs = grid(0.0, std::f32::consts::TAU, 100_000);
        same(&xs, |v| sin_cos(v).0, |x| sin_cos(x).0);
        same(&xs, |v| sin_cos(v).1, |x| sin_cos(x).1);
        for &x in &xs {
            let (s, c) = sin_cos(x);
            let (ws, wc) = wide::f32x4::splat(x).sin_cos();
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (ws.as_array()[0].to_bits(), wc.as_array()[0].to_bits()),
                "{x}"
            );
            assert!(
                (s - x.sin()).abs() < 1e-6 && (c - x.cos()).abs() < 1e-6,
                "{x}"
            );
        }
    }

    #[test]
    fn exp_ln_and_atan2_are_accurate_and_lane_for_lane_the_same() {
        let neg = grid(-100.0, 0.0, 200_000);
        same(&neg, exp_neg::<f32x8>, exp_neg::<f32>);
        for &x in &neg {
            let (got, want) = (exp_neg(x), x.exp());
            if want > 1.2e-38 {
                assert!(ulps(got, want) <= 2, "exp({x}) = {got}, want {want}");
            } else {
                assert!(got <= 1.2e-38, "exp({x}) = {got}");
            }
        }
        let unit: Vec<f32> = (0..200_000).map(|i| (i as f32 + 0.5) / 200_000.0).collect();
        same(&unit, ln::<f32x8>, ln::<f32>);
        let y: Vec<f32> = unit.iter().map(|u| -u * (1.0 - 1e-7)).collect();
        same(&y, ln_1p::<f32x8>, ln_1p::<f32>);
        for &y in &y {
            let (got, want) = (ln_1p(y), y.ln_1p());
            assert!(ulps(got, want) <= 3, "ln_1p({y}) = {got}, want {want}");
        }
        for &u in &unit {
            assert!(
                ulps(ln(u), u.ln()) <= 2 || (ln(u) - u.ln()).abs() < 1e-7,
                "ln({u})"
            );
        }
        // atan2 over the upper half plane: angles between directions.
        let pts: Vec<(f32, f32)> = (0..100_000)
            .map(|i| {
                let a = i as f32 / 100_000.0 * std::f32::consts::PI;
                let r = 0.1 + (i % 17) as f32;
                (r * a.sin().max(0.0), r * a.cos())
            })
            .collect();
        for chunk in pts.chunks(8) {
            let y = f32x8::from_fn(|l| chunk[l % chunk.len()].0);
            let x = f32x8::from_fn(|l| chunk[l % chunk.len()].1);
            let got = atan2_pos(y, x);
            for (l, &(y, x)) in chunk.iter().enumerate() {
                let one = atan2_pos(y, x);
                assert_eq!(got.lane(l).to_bits(), one.to_bits());
                assert!(ulps(one, y.atan2(x)) <= 3, "atan2({y}, {x}) = {one}");
            }
        }
        assert_eq!(atan2_pos(0.0f32, 0.0), 0.0);
        assert_eq!(atan2_pos(0.0f32, -1.0), std::f32::consts::PI);
    }
}
