//! Scalar arithmetic that rounds exactly like `wide`'s lane arithmetic on this build.
//!
//! `wide::f32x8::mul_add` is fused (one rounding) when the build enables FMA on x86, and
//! always on aarch64 with NEON (`vfmaq_f32`); elsewhere it is a multiply followed by an add
//! (two roundings). The scalar reference kernels use
//! these helpers so that, lane for lane, the packet kernels perform the same IEEE operations
//! in the same order as the scalar ones, on either build. `f32::mul_add` is not used
//! unconditionally because without hardware FMA it calls a slow software fma.

/// `a * b + c`, fused exactly when `wide` fuses it.
#[inline(always)]
pub fn mul_add(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(any(
        target_feature = "fma",
        all(target_arch = "aarch64", target_feature = "neon")
    ))]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(any(
        target_feature = "fma",
        all(target_arch = "aarch64", target_feature = "neon")
    )))]
    {
        a * b + c
    }
}

/// `ax*bx + ay*by + az*bz`, evaluated as `fma(az, bz, fma(ay, by, ax*bx))`.
#[inline(always)]
pub fn dot3(ax: f32, ay: f32, az: f32, bx: f32, by: f32, bz: f32) -> f32 {
    mul_add(az, bz, mul_add(ay, by, ax * bx))
}

/// The packet twin of [`dot3`], same operations in the same order.
#[inline(always)]
pub fn dot3x8(
    ax: wide::f32x8,
    ay: wide::f32x8,
    az: wide::f32x8,
    bx: wide::f32x8,
    by: wide::f32x8,
    bz: wide::f32x8,
) -> wide::f32x8 {
    az.mul_add(bz, ay.mul_add(by, ax * bx))
}

/// Threshold below which a ray counts as parallel to a plane: `(n·d)² <= PARALLEL_EPS2 * d·d`
/// with `|n| = 1`, i.e. `|cos| <= 2^-21`. Such a hit would lie more than 2^21 times the ray's
/// distance to the plane away, where f32 coordinates are mostly rounding error, and the sign of
/// `n·d` itself is rounding noise for directions built to be parallel (`n·d` carries an absolute
/// error of a few ulp of 1).
pub const PARALLEL_EPS2: f32 = 1.0 / (1u64 << 42) as f32;

/// Whether a build uses fused multiply-add in the kernels.
pub const FUSED_MUL_ADD: bool = cfg!(any(
    target_feature = "fma",
    all(target_arch = "aarch64", target_feature = "neon")
));

/// `a * b - c`, fused exactly when `wide::f32x8::mul_sub` fuses it.
#[inline(always)]
pub fn mul_sub(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(any(
        target_feature = "fma",
        all(target_arch = "aarch64", target_feature = "neon")
    ))]
    {
        a.mul_add(b, -c)
    }
    #[cfg(not(any(
        target_feature = "fma",
        all(target_arch = "aarch64", target_feature = "neon")
    )))]
    {
        a * b - c
    }
}

/// Lane `l` of a block field, broadcast to all lanes (one `vbroadcastss` from the block).
#[inline(always)]
pub(crate) fn bc(v: &wide::f32x8, l: usize) -> wide::f32x8 {
    wide::f32x8::splat(v.as_array()[l])
}

/// Lane `l` of a block field.
#[inline(always)]
pub(crate) fn ln(v: &wide::f32x8, l: usize) -> f32 {
    v.as_array()[l]
}
