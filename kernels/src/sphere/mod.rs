//! Spheres: storage and intersection, scalar and 8-wide.
//!
//! # The math (the same in every kernel, in the same order)
//! With `f = o - c`, `a = d·d` and `b = f·d`, the ray meets the sphere where
//! `a t² + 2 b t + C = 0`, `C = |o - c|² - r²`; the discriminant is `Δ = b² - aC` and the
//! roots are taken in the stable form `q = -(b + sign(b)·√Δ)`, `t0 = C/q`, `t1 = q/a`, the
//! smallest one above `tmin` being the hit. `Δ >= 0` is the pre-test: when no lane passes
//! it, the roots are skipped.
//!
//! Evaluating `Δ` and `C` is where f32 fails, in two opposite ways, so spheres are kept in
//! two lists, each with the form that is accurate for it:
//!
//! * **Compact spheres** (the usual case) use the perpendicular-distance discriminant of Ray
//!   Tracing Gems ch. 7: with `l` the vector from the centre to the closest point of the
//!   line, `Δ = a (r² - l·l)`. We obtain `a l·l` as `|f × d|²`, so `Δ = a r² - |f × d|²`:
//!   the same quantity, computed without `b`, in 13 vector operations (3 subtractions for
//!   `f`, 6 multiplies/FMAs for the cross product, 3 for its square, 1 FMA for `Δ`), which is
//!   all most (ray, sphere) pairs ever execute. The textbook `b² - aC` cancels catastrophically for a small sphere
//!   seen from far away (r = 1e-3 from 100 away: both terms are ~1e4, their difference
//!   ~1e-6); this form does not. `b` and `C = f·f - r²` are computed only after the
//!   pre-test passes.
//! * **Huge spheres seen from near their surface** (smallpt's walls: r = 1e5, the scene
//!   within 100 of the surface) fail differently: `f = o - c` has components near 1e5, whose
//!   f32 spacing is 0.0078, so `o - c` alone misplaces the wall by up to 0.004, `f·f - r²`
//!   loses everything below ~1e3, and `r² - l·l` is the difference of two numbers near 1e10
//!   for a ray that grazes the wall. These spheres are stored with an **anchor**: a point `p`
//!   on the surface near where rays start (computed in f64 from the f64 scene description),
//!   and its antipode `p' = 2c - p`. Then, exactly, `C = (o - p)·(o - p') + k` with
//!   `k = |p - c|² - r² ≈ 0`, and `o - p` is small, so `C` keeps its absolute precision near
//!   the anchor; `Δ = b² - aC` in the textbook form then has no cancellation to fear, because
//!   near the anchor a grazing ray has small `b` and small `C`.
//!
//! [`Spheres::push`] decides which list a sphere goes to (see there). Sphere ids are global
//! (the order of `push`); on an exact tie in `t` the smaller id wins, in every layout and
//! whichever order the compact list (or its hierarchy, [`Spheres::build_bvh`]) and the huge
//! list are visited in.

mod block;
mod math;

use glam::{DVec3, Vec3};
use wide::f32x8;

use self::block::{
    Block, Huge, intersect_list, intersect_wide_list, intersect8_list, occluded_list,
    occluded_wide_list, occluded8_list,
};
pub(crate) use self::block::{
    Compact, block_intersect, block_intersect_wide, block_intersect8, block_occluded,
    block_occluded_wide, block_occluded8, reduce_closest,
};
pub(crate) use self::math::{Pre, Pre8};
use crate::bvh::Bvh;
use crate::ray::{Hit, Hit8, Ray, Ray8};

/// Which list (and form) a sphere is stored in; see the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Anchor {
    /// Compact: perpendicular-distance discriminant `a r² - |f × d|²`, `C = f·f - r²`.
    Centre,
    /// Huge: anchored `C`, textbook discriminant.
    Surface,
}

/// A list of spheres.
#[derive(Clone, Debug, Default)]
pub struct Spheres {
    compact: Vec<Compact>,
    huge: Vec<Huge>,
    centres: Vec<Vec3>,
    radii: Vec<f32>,
    anchors: Vec<Anchor>,
    /// Anchor point `p` of each sphere (the centre for compact ones).
    anchor_points: Vec<Vec3>,
    /// A hierarchy over the compact spheres, used instead of their flat list when built.
    bvh: Option<Bvh>,
}

impl Spheres {
    pub fn new() -> Self {
        Self::default()
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Centre of sphere `i`, as stored (f32).
    #[inline]
    pub fn centre(&self, i: usize) -> Vec3 {
        self.centres[i]
    }

    #[inline]
    pub fn radius(&self, i: usize) -> f32 {
        self.radii[i]
    }

    #[inline]
    pub fn anchor(&self, i: usize) -> Anchor {
        self.anchors[i]
    }

    /// The anchor point of sphere `i`: the surface point its constant term is relative to
    /// (huge spheres), or its centre (compact ones). The kernels' absolute error for a ray
    /// starting at `o` grows with `|o - anchor|`.
    #[inline]
    pub fn anchor_point(&self, i: usize) -> Vec3 {
        self.anchor_points[i]
    }

    /// Adds a sphere and returns its index, in f32 precision. See [`Spheres::push_f64`].
    pub fn push(&mut self, centre: Vec3, radius: f32, hint: Vec3) -> usize {
        self.push_f64(centre.as_dvec3(), radius as f64, hint.as_dvec3())
    }

    /// Adds a sphere given in f64 (as a scene file describes it) and returns its index.
    ///
    /// `hint` is a point near where rays will start (the middle of the scene, say). A sphere
    /// whose surface passes within one radius of `hint`, and whose surface points can be
    /// stored in f32 to better than 2^-16 of its radius, is stored as a huge sphere anchored
    /// at its surface point nearest to `hint` (computed in f64, so that e.g. a wall at
    /// `y = 81.6` made of a sphere centred at `-1e5 + 81.6` stays at 81.6 rather than at the
    /// 81.6016 that the f32 centre implies). Any other sphere is stored as a compact one.
    /// The caller validates the inputs (finite centre, finite radius > 0); a sphere with a
    /// NaN or non-positive radius is stored but can never be hit.
    ///
    /// A hierarchy built before is dropped (see [`Spheres::build_bvh`]).
    pub fn push_f64(&mut self, centre: DVec3, radius: f64, hint: DVec3) -> usize {
        self.bvh = None;
        let i = self.centres.len();
        let c = centre.as_vec3();
        let r = radius as f32;
        let id = i as i32;
        match huge_anchor(centre, radius, hint) {
            Some((p, q, k)) => {
                Huge::push(&mut self.huge, id, c, p, q, k);
                self.anchors.push(Anchor::Surface);
                self.anchor_points.push(p);
            }
            None => {
                let r2 = if r > 0.0 { r * r } else { f32::NEG_INFINITY };
                Compact::push(&mut self.compact, id, c, r2);
                self.anchors.push(Anchor::Centre);
                self.anchor_points.push(c);
            }
        }
        self.centres.push(c);
        self.radii.push(r);
        i
    }

    /// Builds a hierarchy over the compact spheres, which every query then uses instead of
    /// their flat list (with the same answers, bit for bit); huge spheres stay a flat list.
    /// Nothing is built if no compact sphere can be hit.
    pub fn build_bvh(&mut self) {
        let spheres: Vec<(i32, Vec3, f32)> =
            self.compact.iter().flat_map(|b| b.spheres()).collect();
        self.bvh = Bvh::build(&spheres);
    }

    /// Goes back to the flat list.
    pub fn drop_bvh(&mut self) {
        self.bvh = None;
    }

    /// The hierarchy, if one is built.
    pub fn bvh(&self) -> Option<&Bvh> {
        self.bvh.as_ref()
    }

    /// Number of compact spheres (the ones a hierarchy can hold).
    pub fn compact_len(&self) -> usize {
        self.compact.iter().map(|b| b.n()).sum()
    }

    // ---- one ray ------------------------------------------------------------------------

    /// Closest hit of `ray` among the spheres, updating `hit` if closer than `hit.t`
    /// (which acts as the upper bound). Sphere `i` is reported as id `i` (spheres come first
    /// in a [`crate::Geometry`]). Always inlined, with the flat list's loop: a one-ray
    /// tracer calls it once a ray (the hierarchy's walk is a call of its own).
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray, hit: &mut Hit) {
        let r = Pre::new(ray);
        match &self.bvh {
            Some(bvh) => bvh.intersect(ray, &r, hit),
            None => intersect_list::<true, _>(&self.compact, &r, hit),
        }
        intersect_list::<false, _>(&self.huge, &r, hit);
    }

    /// Whether any sphere is hit in `(tmin, tmax)`; stops at the first one found.
    #[inline(always)]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray);
        let compact = match &self.bvh {
            Some(bvh) => bvh.occluded(ray, &r),
            None => occluded_list(&self.compact, &r, ray.tmax),
        };
        compact || occluded_list(&self.huge, &r, ray.tmax)
    }

    // ---- a packet of 8 rays, one sphere at a time ------------------------------------

    /// Closest hits of eight rays: each sphere is broadcast to all lanes; a sphere is
    /// skipped as soon as no lane passes the pre-test.
    #[inline]
    pub fn intersect8(&self, rays: &Ray8, hit: &mut Hit8) {
        if let Some(bvh) = &self.bvh {
            *hit = self.intersect8_tree(bvh, rays, *hit);
            return;
        }
        let r = Pre8::new(rays);
        intersect8_list::<true, _>(&self.compact, &r, hit);
        intersect8_list::<false, _>(&self.huge, &r, hit);
    }

    /// [`Spheres::intersect8`] through the hierarchy: out of line and by value, so that
    /// the flat path's loop keeps its registers (no local of it lives across the call).
    #[inline(never)]
    fn intersect8_tree(&self, bvh: &Bvh, rays: &Ray8, hit: Hit8) -> Hit8 {
        let (r, mut hit) = (Pre8::new(rays), hit);
        bvh.intersect8(rays, &r, &mut hit);
        intersect8_list::<false, _>(&self.huge, &r, &mut hit);
        hit
    }

    /// Adds to `blocked` the lanes that hit a sphere in `(tmin, tmax)`; returns as soon as
    /// every lane is either blocked or in `settled` (inactive, or an empty interval).
    #[inline]
    pub fn occluded8(&self, rays: &Ray8, blocked: &mut f32x8, settled: f32x8) {
        if (*blocked | settled).all() {
            return;
        }
        if let Some(bvh) = &self.bvh {
            *blocked = self.occluded8_tree(bvh, rays, *blocked, settled);
            return;
        }
        let r = Pre8::new(rays);
        occluded8_list(&self.compact, &r, rays.tmax, blocked, settled);
        if (*blocked | settled).all() {
            return;
        }
        occluded8_list(&self.huge, &r, rays.tmax, blocked, settled);
    }

    /// [`Spheres::occluded8`] through the hierarchy, out of line and by value (see
    /// [`Spheres::intersect8_tree`]).
    #[inline(never)]
    fn occluded8_tree(&self, bvh: &Bvh, rays: &Ray8, blocked: f32x8, settled: f32x8) -> f32x8 {
        let (r, mut blocked) = (Pre8::new(rays), blocked);
        bvh.occluded8(rays, &r, &mut blocked, settled);
        if !(blocked | settled).all() {
            occluded8_list(&self.huge, &r, rays.tmax, &mut blocked, settled);
        }
        blocked
    }

    // ---- one ray against 8 spheres at a time ("SoA primitives") ----------------------

    /// Closest hit of one ray, testing a block of eight spheres per step.
    #[inline]
    pub fn intersect_wide(&self, ray: &Ray, hit: &mut Hit) {
        let r = Pre::new(ray).splat();
        match &self.bvh {
            Some(bvh) => bvh.intersect_wide(ray, hit),
            None => intersect_wide_list::<true, _>(&self.compact, &r, hit),
        }
        intersect_wide_list::<false, _>(&self.huge, &r, hit);
    }

    /// Whether any sphere is hit in `(tmin, tmax)`, eight spheres per step.
    #[inline]
    pub fn occluded_wide(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray).splat();
        let tmax = f32x8::splat(ray.tmax);
        let compact = match &self.bvh {
            Some(bvh) => occluded_wide_tree(bvh, *ray),
            None => occluded_wide_list(&self.compact, &r, tmax),
        };
        compact || occluded_wide_list(&self.huge, &r, tmax)
    }
}

/// [`Spheres::occluded_wide`] through the hierarchy, out of line and by value: the walk
/// needs the ray in memory, and only this copy of it goes there.
#[inline(never)]
fn occluded_wide_tree(bvh: &Bvh, ray: Ray) -> bool {
    bvh.occluded_wide(&ray)
}

/// For a sphere that should be stored as huge (see [`Spheres::push_f64`]), its anchor `p`,
/// antipode `p'` and `k`; `None` for a compact sphere.
fn huge_anchor(c: DVec3, r: f64, hint: DVec3) -> Option<(Vec3, Vec3, f32)> {
    if !(r > 0.0 && r.is_finite() && c.is_finite() && hint.is_finite()) {
        return None;
    }
    let v = hint - c;
    let dist = v.length();
    // The hint must be within one radius of the surface for the anchor to help.
    if dist <= 0.0 || dist.is_nan() || (dist - r).abs() >= r {
        return None;
    }
    let x = c + v * (r / dist); // the exact surface point nearest the hint
    let y = c - v * (r / dist); // its antipode
    let (p, q) = (x.as_vec3(), y.as_vec3());
    // Both must be storable to better than 2^-16 of the radius.
    let ulp = |v: Vec3| {
        let m = v.abs().max_element();
        (f32::from_bits(m.to_bits() + 1) - m) as f64
    };
    if !(p.is_finite() && q.is_finite()) || ulp(p).max(ulp(q)) > r / 65536.0 {
        return None;
    }
    // k such that the quadric (z - p)·(z - p') + k = 0 passes through the exact point x.
    let k = -(x - p.as_dvec3()).dot(x - q.as_dvec3());
    Some((p, q, k as f32))
}
