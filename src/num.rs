//! Float predicates that say what they do with NaN.

/// `x > 0`: false for NaN, so `!positive(x)` reads "not positive, or NaN" (the comparison
/// spelt out, `!(x > 0.0)`, is what clippy's `neg_cmp_op_on_partial_ord` flags).
#[inline(always)]
pub fn positive(x: f32) -> bool {
    x > 0.0
}

/// `x > 0` in f64, false for NaN.
#[inline(always)]
pub fn positive64(x: f64) -> bool {
    x > 0.0
}
