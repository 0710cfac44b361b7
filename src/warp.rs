//! Warps from the unit square to directions, with their densities (per steradian), and
//! the vector helpers shading shares; written over the lane width.

use std::f32::consts::{FRAC_1_PI, TAU};

use crate::lanes::{F, Lanes, Real, V, V3, math};

/// `1 / π`.
pub const INV_PI: f32 = FRAC_1_PI;

/// Density of [`uniform_hemisphere`]: `1 / 2π`.
pub const UNIFORM_HEMISPHERE_PDF: f32 = 0.5 * FRAC_1_PI;

#[inline(always)]
fn c<L: Lanes>(x: f32) -> F<L> {
    F::<L>::splat(x)
}

/// `local` (z up) expressed in the frame whose z axis is the unit vector `n`.
#[inline(always)]
pub fn to_world<L: Lanes>(local: V<L>, n: V<L>) -> V<L> {
    let (t, b) = n.any_orthonormal_pair();
    t * local.x + b * local.y + n * local.z
}

/// Cosine-weighted direction on the hemisphere around +z; density `cos θ / π`.
#[inline(always)]
pub fn cosine_hemisphere<L: Lanes>(u: [F<L>; 2]) -> V<L> {
    let r = u[0].sqrt();
    let (s, co) = math::sin_cos(c::<L>(TAU) * u[1]);
    V3::new(
        r * co,
        r * s,
        (F::<L>::one() - u[0]).max(F::<L>::zero()).sqrt(),
    )
}

/// Uniform direction on the hemisphere around +z; density [`UNIFORM_HEMISPHERE_PDF`].
#[inline(always)]
pub fn uniform_hemisphere<L: Lanes>(u: [F<L>; 2]) -> V<L> {
    let z = u[0];
    let r = (F::<L>::one() - z * z).max(F::<L>::zero()).sqrt();
    let (s, co) = math::sin_cos(c::<L>(TAU) * u[1]);
    V3::new(r * co, r * s, z)
}

/// Uniform direction on the unit sphere; density `1 / 4π`.
#[inline(always)]
pub fn uniform_sphere<L: Lanes>(u: [F<L>; 2]) -> V<L> {
    let z = F::<L>::one() - c::<L>(2.0) * u[0];
    let r = (F::<L>::one() - z * z).max(F::<L>::zero()).sqrt();
    let (s, co) = math::sin_cos(c::<L>(TAU) * u[1]);
    V3::new(r * co, r * s, z)
}

/// Mirror reflection of `w` about the unit normal `n`.
#[inline(always)]
pub fn reflect<L: Lanes>(w: V<L>, n: V<L>) -> V<L> {
    n * (c::<L>(2.0) * w.dot(n)) - w
}

/// Angle between two unit vectors, accurate for small angles too.
#[inline(always)]
pub fn angle_between<L: Lanes>(a: V<L>, b: V<L>) -> F<L> {
    math::atan2_pos(a.cross(b).length(), a.dot(b))
}

/// The normal flipped to the side of `w`, and `cos θ` of `w` against it.
#[inline(always)]
pub fn facing<L: Lanes>(w: V<L>, n: V<L>) -> (V<L>, F<L>) {
    let cos = w.dot(n);
    let back = cos.lt(F::<L>::zero());
    (V3::select(back, -n, n), F::<L>::select(back, -cos, cos))
}

/// The power heuristic (β = 2) weight of a strategy with density `a` against one with `b`,
/// in the ratio form `1 / (1 + (b/a)²)`: no overflow or underflow of the squares, so
/// `h(a, b) + h(b, a) = 1` for all non-negative densities (½ each when both are infinite).
#[inline(always)]
pub fn power_heuristic<L: Lanes>(a: F<L>, b: F<L>) -> F<L> {
    let r = b / a;
    let w = F::<L>::one() / (F::<L>::one() + r * r);
    let both_infinite = r.ne(r) & a.gt(F::<L>::zero());
    let w = F::<L>::select(both_infinite, c::<L>(0.5), w);
    F::<L>::select(a.gt(F::<L>::zero()), w, F::<L>::zero())
}

/// `1 - cos θmax` of the cone a sphere of squared radius `r2` subtends from squared
/// distance `d2 > r2`, in f64: `1 - √(1 - sin²)`, and where that difference would cancel
/// (sin² < 1e-4, small or distant spheres) its series `sin²/2 + sin⁴/8 + sin⁶/16`, whose
/// next term is below 1e-13 of it. Either is within 1e-11 of the exact value, relative
/// (far below f32's precision), and the series runs beside the square root instead of a
/// division after it, which keeps the cone sample's chain of dependent divisions and
/// roots short.
#[inline(always)]
pub fn one_minus_cos_cone<T: Real<Elem = f64>>(r2: T, d2: T) -> T {
    let sin2 = r2 / d2;
    let direct = T::one() - (T::one() - sin2).max(T::zero()).sqrt();
    let series = sin2 * (T::splat(0.5) + sin2 * (T::splat(0.125) + sin2 * T::splat(0.0625)));
    T::select(sin2.lt(T::splat(1e-4)), series, direct)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::W1;

    #[test]
    fn small_angles_are_accurate() {
        let a = V3::new(0.0, 0.0, 1.0);
        let b = V3::new(1e-5f32.sin(), 0.0, 1e-5f32.cos());
        assert!((angle_between::<W1>(a, b) - 1e-5).abs() < 1e-9);
    }

    #[test]
    fn cone_cosine_is_accurate_at_every_size() {
        // Against sin²/(1 + cos), which does not cancel, from tiny cones to near-hemispheres
        // (both sides of the series' threshold).
        for k in 0..=120 {
            let sin2 = 10f64.powf(-12.0 + 0.1 * k as f64).min(0.999_999);
            let exact = sin2 / (1.0 + (1.0 - sin2).sqrt());
            let got = one_minus_cos_cone(sin2 * 4.0, 4.0);
            assert!(
                (got - exact).abs() <= 1e-11 * exact,
                "sin² {sin2}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn power_heuristic_limits() {
        let h = power_heuristic::<W1>;
        assert_eq!(h(1.0, 0.0), 1.0);
        assert_eq!(h(0.0, 1.0), 0.0);
        assert!((h(1.0, 1.0) - 0.5).abs() < 1e-7);
        assert_eq!(h(f32::INFINITY, 1.0), 1.0);
        assert_eq!(h(1.0, f32::INFINITY), 0.0);
        assert_eq!(h(0.0, 0.0), 0.0);
        // The two weights sum to one where a² or b² would overflow or underflow.
        for (a, b) in [
            (3e20f32, 3e20),
            (3e20, 1e20),
            (f32::INFINITY, f32::INFINITY),
            (1e-25, 1e-30),
            (1e-25, 3e-25),
            (f32::MAX, 1.0),
        ] {
            let s = h(a, b) + h(b, a);
            assert!((s - 1.0).abs() < 1e-6, "h({a}, {b}) + h({b}, {a}) = {s}");
        }
        assert!((h(3e20, 3e20) - 0.5).abs() < 1e-7);
        assert!((h(1e-25, 1e-30) - 1.0).abs() < 1e-6);
    }
}
