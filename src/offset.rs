//! Error bounds of surface points: how far off its surface a point may lie as the kernels
//! compute it, so that a ray spawned from it starts on the right side, and a shadow ray
//! toward it stops short of it by exactly that bound.
//!
//! The kernels' error in the constant term `C` of a sphere for an origin at height `h` above
//! it is about `2r·ε·(|o| + |c|)` (compact) or `2r·ε·|o - p|` (anchored at `p`), against
//! `C ≈ 2 r h`; planes lose about `ε·(|o| + |p|)` in `n·(p - o)`. A bound of
//! [`OFFSET_ULPS`] times that keeps a ray's origin on its side of the surface with room for
//! the rounding of the offset itself.

use glam::Vec3;

use crate::lanes::{F, Lanes, M, Mask, Real, V};

/// Multiple of f32 epsilon in the offset bounds.
pub const OFFSET_ULPS: f32 = 8.0;

/// The relative offset bound: a point's bound is `OFFSET_EPS` times its scale.
pub const OFFSET_EPS: f32 = f32::EPSILON * OFFSET_ULPS;

/// The largest magnitude of a vector's components.
#[inline]
pub fn max_abs(v: Vec3) -> f32 {
    v.abs().max_element()
}

/// What the offset bound of a point `y` on one sphere needs of it, kept once per sphere:
/// the scale is `(max|y| + k0) + k1` about the centre (`k0` the centre's largest magnitude,
/// `k1` the radius), or `max|y| + max|y − anchor|` for a huge sphere anchored at its
/// surface.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointErr {
    pub surface_anchor: bool,
    pub anchor: Vec3,
    pub k0: f32,
    pub k1: f32,
}

impl PointErr {
    /// The bound of a compact sphere of centre `c` and radius `r`, as stored in f32.
    pub fn compact(c: Vec3, r: f32) -> PointErr {
        PointErr {
            surface_anchor: false,
            anchor: c,
            k0: max_abs(c),
            k1: r,
        }
    }

    /// The bound of a huge sphere anchored at its surface point `anchor`.
    pub fn anchored(anchor: Vec3, r: f32) -> PointErr {
        PointErr {
            surface_anchor: true,
            anchor,
            k0: max_abs(anchor),
            k1: r,
        }
    }
}

/// The offset bounds of points `y` in lanes, each on a sphere with bound constants `e`
/// ([`PointErr`], one a lane).
#[inline(always)]
pub fn bound<L: Lanes>(e: &PointErrs<L>, y: V<L>) -> F<L> {
    let m = y.abs().max_element();
    let mut scale = m + e.k0 + e.k1;
    if e.anchored.any() {
        let s = m + (y - e.anchor).abs().max_element();
        scale = F::<L>::select(e.anchored, s, scale);
    }
    F::<L>::splat(OFFSET_EPS) * scale
}

/// [`PointErr`]s in lanes.
#[derive(Clone, Copy, Debug)]
pub struct PointErrs<L: Lanes> {
    pub anchored: M<L>,
    pub anchor: V<L>,
    pub k0: F<L>,
    pub k1: F<L>,
}

impl<L: Lanes> PointErrs<L> {
    /// Lane `l` takes `e(l)`.
    #[inline(always)]
    pub fn gather<'a>(e: impl Fn(usize) -> &'a PointErr) -> Self {
        let mut bits = 0;
        for l in 0..L::N {
            bits |= (e(l).surface_anchor as u32) << l;
        }
        let f = |g: fn(&PointErr) -> f32| F::<L>::from_fn(|l| g(e(l)));
        PointErrs {
            anchored: M::<L>::from_bitmask(bits),
            anchor: crate::lanes::V3::new(f(|e| e.anchor.x), f(|e| e.anchor.y), f(|e| e.anchor.z)),
            k0: f(|e| e.k0),
            k1: f(|e| e.k1),
        }
    }
}
