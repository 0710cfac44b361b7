//! Wide nodes (eight children's boxes in structure-of-arrays form) and the ray–box tests
//! of one ray and of a packet against them.
//!
//! # Conservative boxes
//! A hierarchy may skip a sphere only if the flat list could not have hit it, or the two
//! would disagree. The sphere kernels' rounding places a computed hit up to a few ulps of
//! `|o - c| + r` off the exact sphere (the subtraction `o - c` is exact to a relative `u`,
//! and every later step is relative to it too), so every box is padded by `PAD` (2^-16,
//! about 250 ulps) of that distance: statically by `PAD·(r + |c - m|)` around each sphere
//! (with `m` the hierarchy's origin, which node planes are stored relative to), and per
//! ray by `PAD·|o - m|`, since `|o - c| <= |o - m| + |c - m|`. The padding also covers the
//! slab test's own rounding. Box planes are rounded outwards to f32.
//!
//! The slab test subtracts before it multiplies (`(plane - o)·(1/d)`), so that a direction
//! component of zero gives `±inf`, never `0·inf`, except for a ray lying exactly in a
//! padded plane, which is outside the box it pads, where either answer is safe.

use glam::Vec3;
use wide::f32x8;

use crate::ray::{LANES, Ray, Ray8};

/// Relative padding of boxes; see the module docs.
pub(crate) const PAD: f32 = 1.0 / 65536.0;

/// A child slot without a child.
pub(crate) const EMPTY: u32 = u32::MAX;
/// Bit marking a child reference as a leaf (the rest is the leaf's index).
pub(crate) const LEAF: u32 = 1 << 31;

/// Up to eight children; slots past the last child are [`EMPTY`] and their boxes empty
/// (`lo = +inf`, `hi = -inf`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Node {
    /// Box planes relative to the hierarchy's origin, one lane per child:
    /// `[lo x, lo y, lo z, hi x, hi y, hi z]`.
    pub(crate) planes: [f32x8; 6],
    pub(crate) child: [u32; LANES],
}

impl Node {
    pub(crate) const EMPTY: Node = Node {
        planes: [
            f32x8::splat(f32::INFINITY),
            f32x8::splat(f32::INFINITY),
            f32x8::splat(f32::INFINITY),
            f32x8::splat(f32::NEG_INFINITY),
            f32x8::splat(f32::NEG_INFINITY),
            f32x8::splat(f32::NEG_INFINITY),
        ],
        child: [EMPTY; LANES],
    };

    /// The bit set of the slots holding a child. Only these may be entered: a ray whose
    /// padded origin overflows gets NaN slab distances, which pass every box, empty or not.
    #[inline(always)]
    pub(crate) fn occupied(&self) -> u32 {
        let child: wide::i32x8 = wide::bytemuck::cast(self.child);
        (!child.simd_eq(wide::i32x8::splat(EMPTY as i32))).to_bitmask() as u32
    }

    /// Puts child `c` (reference `child`, box `lo..hi`) in slot `c`.
    pub(crate) fn set(&mut self, c: usize, child: u32, lo: [f32; 3], hi: [f32; 3]) {
        for a in 0..3 {
            self.planes[a].as_mut_array()[c] = lo[a];
            self.planes[a + 3].as_mut_array()[c] = hi[a];
        }
        self.child[c] = child;
    }
}

/// One ray, prepared for box tests: per axis, the index of its near and far plane (by the
/// sign of the direction) and the padded origin each is measured from.
pub(crate) struct RayBox {
    inv: [f32; 3],
    near: [usize; 3],
    far: [usize; 3],
    o_near: [f32; 3],
    o_far: [f32; 3],
    tmin: f32,
}

impl RayBox {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray, origin: Vec3) -> Self {
        let o = ray.origin - origin;
        let pad = PAD * o.abs().max_element();
        let (mut near, mut far) = ([0; 3], [0; 3]);
        let (mut o_near, mut o_far, mut inv) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        for a in 0..3 {
            inv[a] = 1.0 / ray.dir[a];
            // The near plane is the low one (moved down by the pad) for a positive
            // direction; moving the plane down is moving the origin up.
            let (s, planes) = if inv[a].is_sign_negative() {
                (-pad, (a + 3, a))
            } else {
                (pad, (a, a + 3))
            };
            (near[a], far[a]) = planes;
            (o_near[a], o_far[a]) = (o[a] + s, o[a] - s);
        }
        RayBox {
            inv,
            near,
            far,
            o_near,
            o_far,
            tmin: ray.tmin,
        }
    }

    /// Entry distance into child `c`'s box if the ray meets it within `(tmin, tmax)`.
    #[inline(always)]
    pub(crate) fn hit(&self, node: &Node, c: usize, tmax: f32) -> Option<f32> {
        let (mut tn, mut tf) = (self.tmin, tmax);
        for a in 0..3 {
            let t0 = (node.planes[self.near[a]].as_array()[c] - self.o_near[a]) * self.inv[a];
            let t1 = (node.planes[self.far[a]].as_array()[c] - self.o_far[a]) * self.inv[a];
            if t0 > tn {
                tn = t0;
            }
            if t1 < tf {
                tf = t1;
            }
        }
        (tn <= tf).then_some(tn)
    }

    /// Entry distances into all eight children's boxes, and the mask of those met within
    /// `(tmin, tmax)`.
    #[inline(always)]
    pub(crate) fn hit8(&self, node: &Node, tmax: f32) -> (f32x8, f32x8) {
        let s = f32x8::splat;
        let (mut tn, mut tf) = (s(self.tmin), s(tmax));
        for a in 0..3 {
            let inv = s(self.inv[a]);
            let t0 = (node.planes[self.near[a]] - s(self.o_near[a])) * inv;
            let t1 = (node.planes[self.far[a]] - s(self.o_far[a])) * inv;
            tn = t0.fast_max(tn);
            tf = t1.fast_min(tf);
        }
        (tn, tn.simd_le(tf))
    }
}

/// Eight rays, prepared for box tests. Lanes may point different ways, so each axis takes
/// both planes and orders them per lane.
pub(crate) struct PacketBox {
    inv: [f32x8; 3],
    /// Origins the low and the high plane are measured from (padded apart).
    o_lo: [f32x8; 3],
    o_hi: [f32x8; 3],
    tmin: f32x8,
}

impl PacketBox {
    #[inline(always)]
    pub(crate) fn new(rays: &Ray8, origin: Vec3) -> Self {
        let o = [
            rays.ox - f32x8::splat(origin.x),
            rays.oy - f32x8::splat(origin.y),
            rays.oz - f32x8::splat(origin.z),
        ];
        let pad = f32x8::splat(PAD) * o[0].abs().max(o[1].abs()).max(o[2].abs());
        let d = [rays.dx, rays.dy, rays.dz];
        PacketBox {
            inv: d.map(|d| f32x8::ONE / d),
            o_lo: o.map(|o| o + pad),
            o_hi: o.map(|o| o - pad),
            tmin: rays.tmin,
        }
    }

    /// Entry distances of the eight rays into child `c`'s box, and the mask of lanes that
    /// meet it within `(tmin, tmax)`.
    #[inline(always)]
    pub(crate) fn hit(&self, node: &Node, c: usize, tmax: f32x8) -> (f32x8, f32x8) {
        let (mut tn, mut tf) = (self.tmin, tmax);
        for a in 0..3 {
            let lo = f32x8::splat(node.planes[a].as_array()[c]);
            let hi = f32x8::splat(node.planes[a + 3].as_array()[c]);
            let t0 = (lo - self.o_lo[a]) * self.inv[a];
            let t1 = (hi - self.o_hi[a]) * self.inv[a];
            tn = t0.fast_min(t1).fast_max(tn);
            tf = t0.fast_max(t1).fast_min(tf);
        }
        (tn, tn.simd_le(tf))
    }
}
