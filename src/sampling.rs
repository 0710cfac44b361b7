//! Warps from the unit square to directions, with their densities (per steradian).

use std::f32::consts::{FRAC_1_PI, TAU};

use crate::num::positive;
use glam::Vec3;

/// `local` (z up) expressed in the frame whose z axis is `n`.
#[inline]
pub fn to_world(local: Vec3, n: Vec3) -> Vec3 {
    let (t, b) = n.any_orthonormal_pair();
    t * local.x + b * local.y + n * local.z
}

/// `(sin x, cos x)` through `wide`'s polynomial (no libm call; a few ulp).
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let (s, c) = wide::f32x4::splat(x).sin_cos();
    (s.as_array()[0], c.as_array()[0])
}

/// Cosine-weighted direction on the hemisphere around +z; density `cos θ / π`.
#[inline]
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let r = u[0].sqrt();
    let (s, c) = sin_cos(TAU * u[1]);
    Vec3::new(r * c, r * s, (1.0 - u[0]).max(0.0).sqrt())
}

/// Uniform direction on the hemisphere around +z; density `1 / 2π`.
#[inline]
pub fn uniform_hemisphere(u: [f32; 2]) -> Vec3 {
    let z = u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = sin_cos(TAU * u[1]);
    Vec3::new(r * c, r * s, z)
}

pub const UNIFORM_HEMISPHERE_PDF: f32 = 0.5 * FRAC_1_PI;

/// Uniform direction on the unit sphere; density `1 / 4π`.
#[inline]
pub fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = sin_cos(TAU * u[1]);
    Vec3::new(r * c, r * s, z)
}

/// The power heuristic (β = 2) weight of a strategy with density `a` against one with `b`,
/// in the ratio form `1 / (1 + (b/a)²)`: no overflow or underflow of the squares, so
/// `h(a, b) + h(b, a) = 1` for all non-negative densities (½ each when both are infinite).
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    if !positive(a) {
        return 0.0;
    }
    let r = b / a;
    if r.is_nan() {
        return 0.5; // both infinite
    }
    1.0 / (1.0 + r * r)
}

/// Mirror reflection of `w` about the unit normal `n`.
#[inline]
pub fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    2.0 * w.dot(n) * n - w
}

/// Angle between two unit vectors, accurate for small angles too.
#[inline]
pub fn angle_between(a: Vec3, b: Vec3) -> f32 {
    a.cross(b).length().atan2(a.dot(b))
}

/// `1 - cos θmax` of the cone a sphere of squared radius `r2` subtends from squared
/// distance `d2 > r2`, without cancellation for small spheres: `sin²/(1 + cos)`. Squares in,
/// so that no square root stands before the division.
#[inline]
pub fn one_minus_cos_cone(r2: f64, d2: f64) -> f64 {
    let sin2 = r2 / d2;
    let cos = (1.0 - sin2).max(0.0).sqrt();
    sin2 / (1.0 + cos)
}

pub const INV_PI: f32 = FRAC_1_PI;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_matches_libm() {
        for i in 0..10_000 {
            let x = i as f32 * (TAU / 10_000.0);
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 1e-6 && (c - x.cos()).abs() < 1e-6,
                "{x}"
            );
        }
    }

    #[test]
    fn small_angles_are_accurate() {
        let a = Vec3::Z;
        let b = Vec3::new(1e-5f32.sin(), 0.0, 1e-5f32.cos());
        assert!((angle_between(a, b) - 1e-5).abs() < 1e-9);
    }

    #[test]
    fn power_heuristic_limits() {
        assert_eq!(power_heuristic(1.0, 0.0), 1.0);
        assert_eq!(power_heuristic(0.0, 1.0), 0.0);
        assert!((power_heuristic(1.0, 1.0) - 0.5).abs() < 1e-7);
        assert_eq!(power_heuristic(f32::INFINITY, 1.0), 1.0);
        assert_eq!(power_heuristic(1.0, f32::INFINITY), 0.0);
        assert_eq!(power_heuristic(0.0, 0.0), 0.0);
        // The two weights sum to one where a² or b² would overflow or underflow.
        for (a, b) in [
            (3e20f32, 3e20),
            (3e20, 1e20),
            (f32::INFINITY, f32::INFINITY),
            (1e-25, 1e-30),
            (1e-25, 3e-25),
            (f32::MAX, 1.0),
        ] {
            let s = power_heuristic(a, b) + power_heuristic(b, a);
            assert!((s - 1.0).abs() < 1e-6, "h({a}, {b}) + h({b}, {a}) = {s}");
        }
        assert!((power_heuristic(3e20, 3e20) - 0.5).abs() < 1e-7);
        assert!((power_heuristic(1e-25, 1e-30) - 1.0).abs() < 1e-6);
    }
}
