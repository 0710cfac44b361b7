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
//! (the order of `push`); within the kernels the compact list is scanned first, then the
//! huge list, and on an exact tie in `t` the first one scanned wins, identically in every
//! layout.

use glam::{DVec3, Vec3};
use wide::{f32x8, i32x8};

use crate::math::{bc, dot3, dot3x8, ln, mul_sub};
use crate::ray::{Hit, Hit8, LANES, Ray, Ray8};

/// Eight compact spheres in structure-of-arrays form (Embree's "SoA primitives" block).
#[derive(Clone, Copy, Debug)]
struct Compact {
    cx: f32x8,
    cy: f32x8,
    cz: f32x8,
    r2: f32x8,
    id: i32x8,
    /// Lanes in use (1..=8); the others hold a sphere nothing can hit (`r² = -inf`).
    n: usize,
}

/// Eight huge, surface-anchored spheres.
#[derive(Clone, Copy, Debug)]
struct Huge {
    cx: f32x8,
    cy: f32x8,
    cz: f32x8,
    px: f32x8,
    py: f32x8,
    pz: f32x8,
    qx: f32x8,
    qy: f32x8,
    qz: f32x8,
    k: f32x8,
    id: i32x8,
    /// Lanes in use; the others have `k = +inf`, so `Δ = -inf` (or NaN): never hit.
    n: usize,
}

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
}

/// Per-ray values hoisted out of the primitive loop.
struct Pre {
    ox: f32,
    oy: f32,
    oz: f32,
    dx: f32,
    dy: f32,
    dz: f32,
    a: f32,
    inv_a: f32,
    tmin: f32,
}

impl Pre {
    fn new(r: &Ray) -> Self {
        let (d, o) = (r.dir, r.origin);
        let a = dot3(d.x, d.y, d.z, d.x, d.y, d.z);
        Pre {
            ox: o.x,
            oy: o.y,
            oz: o.z,
            dx: d.x,
            dy: d.y,
            dz: d.z,
            a,
            inv_a: 1.0 / a,
            tmin: r.tmin,
        }
    }

    fn splat(&self) -> Pre8 {
        let s = f32x8::splat;
        Pre8 {
            ox: s(self.ox),
            oy: s(self.oy),
            oz: s(self.oz),
            dx: s(self.dx),
            dy: s(self.dy),
            dz: s(self.dz),
            a: s(self.a),
            inv_a: s(self.inv_a),
            tmin: s(self.tmin),
        }
    }
}

/// Per-packet values hoisted out of the primitive loop.
struct Pre8 {
    ox: f32x8,
    oy: f32x8,
    oz: f32x8,
    dx: f32x8,
    dy: f32x8,
    dz: f32x8,
    a: f32x8,
    inv_a: f32x8,
    tmin: f32x8,
}

impl Pre8 {
    // Inlined: as a call it returned its nine registers through memory, once per
    // packet and kernel.
    #[inline(always)]
    fn new(r: &Ray8) -> Self {
        let a = dot3x8(r.dx, r.dy, r.dz, r.dx, r.dy, r.dz);
        // Inactive lanes get NaN in `a` and `inv_a`, with the sign bit set: their
        // discriminant is that NaN (x86 propagates a NaN operand), so they never pass the
        // pre-test in either form and never defeat the sign-bit early-out.
        let nan = f32x8::splat(-f32::NAN);
        Pre8 {
            ox: r.ox,
            oy: r.oy,
            oz: r.oz,
            dx: r.dx,
            dy: r.dy,
            dz: r.dz,
            a: r.active.select(a, nan),
            inv_a: r.active.select(f32x8::ONE / a, nan),
            tmin: r.tmin,
        }
    }
}

// ---------------------------------------------------------------------------------------
// The per-(ray, sphere) math, scalar and 8-wide, line for line. `compact_pretest` returns
// (Δ, f); `huge_pretest` returns (b, Δ, C). The pre-test is `Δ >= 0`. `root` gives the
// smallest root above tmin (NaN or a value <= tmin when there is none).
// ---------------------------------------------------------------------------------------

#[inline(always)]
fn compact_pretest(r: &Pre, cx: f32, cy: f32, cz: f32, r2: f32) -> (f32, [f32; 3]) {
    let fx = r.ox - cx;
    let fy = r.oy - cy;
    let fz = r.oz - cz;
    // w = f × d, |w|² = a |l|², so Δ = a r² - |w|².
    let wx = mul_sub(fy, r.dz, fz * r.dy);
    let wy = mul_sub(fz, r.dx, fx * r.dz);
    let wz = mul_sub(fx, r.dy, fy * r.dx);
    let disc = mul_sub(r.a, r2, dot3(wx, wy, wz, wx, wy, wz));
    (disc, [fx, fy, fz])
}

#[inline(always)]
fn compact_pretest8(r: &Pre8, cx: f32x8, cy: f32x8, cz: f32x8, r2: f32x8) -> (f32x8, [f32x8; 3]) {
    let fx = r.ox - cx;
    let fy = r.oy - cy;
    let fz = r.oz - cz;
    let wx = fy.mul_sub(r.dz, fz * r.dy);
    let wy = fz.mul_sub(r.dx, fx * r.dz);
    let wz = fx.mul_sub(r.dy, fy * r.dx);
    let disc = r.a.mul_sub(r2, dot3x8(wx, wy, wz, wx, wy, wz));
    (disc, [fx, fy, fz])
}

#[inline(always)]
fn compact_b(r: &Pre, f: [f32; 3]) -> f32 {
    dot3(f[0], f[1], f[2], r.dx, r.dy, r.dz)
}

#[inline(always)]
fn compact_b8(r: &Pre8, f: [f32x8; 3]) -> f32x8 {
    dot3x8(f[0], f[1], f[2], r.dx, r.dy, r.dz)
}

#[inline(always)]
fn compact_c(f: [f32; 3], r2: f32) -> f32 {
    dot3(f[0], f[1], f[2], f[0], f[1], f[2]) - r2
}

#[inline(always)]
fn compact_c8(f: [f32x8; 3], r2: f32x8) -> f32x8 {
    dot3x8(f[0], f[1], f[2], f[0], f[1], f[2]) - r2
}

#[inline(always)]
fn huge_pretest(r: &Pre, c: [f32; 3], p: [f32; 3], q: [f32; 3], k: f32) -> (f32, f32, f32) {
    let fx = r.ox - c[0];
    let fy = r.oy - c[1];
    let fz = r.oz - c[2];
    let b = dot3(fx, fy, fz, r.dx, r.dy, r.dz);
    let gx = r.ox - p[0];
    let gy = r.oy - p[1];
    let gz = r.oz - p[2];
    let ux = r.ox - q[0];
    let uy = r.oy - q[1];
    let uz = r.oz - q[2];
    let cc = dot3(gx, gy, gz, ux, uy, uz) + k;
    let disc = mul_sub(b, b, r.a * cc);
    (b, disc, cc)
}

#[inline(always)]
fn huge_pretest8(
    r: &Pre8,
    c: [f32x8; 3],
    p: [f32x8; 3],
    q: [f32x8; 3],
    k: f32x8,
) -> (f32x8, f32x8, f32x8) {
    let fx = r.ox - c[0];
    let fy = r.oy - c[1];
    let fz = r.oz - c[2];
    let b = dot3x8(fx, fy, fz, r.dx, r.dy, r.dz);
    let gx = r.ox - p[0];
    let gy = r.oy - p[1];
    let gz = r.oz - p[2];
    let ux = r.ox - q[0];
    let uy = r.oy - q[1];
    let uz = r.oz - q[2];
    let cc = dot3x8(gx, gy, gz, ux, uy, uz) + k;
    let disc = b.mul_sub(b, r.a * cc);
    (b, disc, cc)
}

#[inline(always)]
fn root(r: &Pre, b: f32, disc: f32, cc: f32) -> f32 {
    let q = -(b + disc.sqrt().copysign(b));
    let t0 = cc / q;
    let t1 = q * r.inv_a;
    let (tn, tf) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
    if tn > r.tmin { tn } else { tf }
}

#[inline(always)]
fn root8(r: &Pre8, b: f32x8, disc: f32x8, cc: f32x8) -> f32x8 {
    let q = -(b + disc.sqrt().copysign(b));
    let t0 = cc / q;
    let t1 = q * r.inv_a;
    let near_first = t0.simd_lt(t1);
    let (tn, tf) = (near_first.select(t0, t1), near_first.select(t1, t0));
    tn.simd_gt(r.tmin).select(tn, tf)
}

/// The scalar pre-test, `Δ >= 0`: false for NaN, exactly like the packet mask `simd_ge`.
#[inline(always)]
fn passes(x: f32) -> bool {
    x >= 0.0
}

/// The packet early-out: true when every lane's sign bit is set, so that no lane can pass
/// `Δ >= 0`. It is one `vmovmskps` instead of a compare and a test. It is conservative: a
/// lane holding -0.0 (which passes) cannot occur, since `Δ` is computed as `x - y` with
/// `x, y >= 0`, where an exact zero is +0.0; a NaN with a clear sign bit only sends the
/// packet on to the exact mask `Δ >= 0`, which rejects it. Inactive lanes carry a NaN with
/// the sign set (see [`Pre8::new`]), so they never cause the slow path.
#[inline(always)]
fn maybe_none(disc: f32x8) -> bool {
    disc.to_bitmask() == 0xff
}

// ---------------------------------------------------------------------------------------
// Per block: the scalar test of lane l, the packet test of lane l broadcast to eight rays,
// and the wide test of one ray against all eight lanes. `None` = no lane passed the pre-test.
// ---------------------------------------------------------------------------------------

trait Block {
    fn n(&self) -> usize;
    fn id(&self) -> &i32x8;
    fn scalar(&self, r: &Pre, l: usize) -> Option<f32>;
    fn packet(&self, r: &Pre8, l: usize) -> Option<(f32x8, f32x8)>;
    fn wide(&self, r: &Pre8) -> Option<(f32x8, f32x8)>;
}

impl Block for Compact {
    fn n(&self) -> usize {
        self.n
    }

    fn id(&self) -> &i32x8 {
        &self.id
    }

    #[inline(always)]
    fn scalar(&self, r: &Pre, l: usize) -> Option<f32> {
        let r2 = ln(&self.r2, l);
        let (disc, f) = compact_pretest(r, ln(&self.cx, l), ln(&self.cy, l), ln(&self.cz, l), r2);
        if !passes(disc) {
            return None;
        }
        Some(root(r, compact_b(r, f), disc, compact_c(f, r2)))
    }

    #[inline(always)]
    fn packet(&self, r: &Pre8, l: usize) -> Option<(f32x8, f32x8)> {
        let r2 = bc(&self.r2, l);
        let (disc, f) = compact_pretest8(r, bc(&self.cx, l), bc(&self.cy, l), bc(&self.cz, l), r2);
        if maybe_none(disc) {
            return None;
        }
        let pass = disc.simd_ge(f32x8::ZERO);
        Some((pass, root8(r, compact_b8(r, f), disc, compact_c8(f, r2))))
    }

    #[inline(always)]
    fn wide(&self, r: &Pre8) -> Option<(f32x8, f32x8)> {
        let (disc, f) = compact_pretest8(r, self.cx, self.cy, self.cz, self.r2);
        if maybe_none(disc) {
            return None;
        }
        let pass = disc.simd_ge(f32x8::ZERO);
        Some((
            pass,
            root8(r, compact_b8(r, f), disc, compact_c8(f, self.r2)),
        ))
    }
}

impl Block for Huge {
    fn n(&self) -> usize {
        self.n
    }

    fn id(&self) -> &i32x8 {
        &self.id
    }

    #[inline(always)]
    fn scalar(&self, r: &Pre, l: usize) -> Option<f32> {
        let c = [ln(&self.cx, l), ln(&self.cy, l), ln(&self.cz, l)];
        let p = [ln(&self.px, l), ln(&self.py, l), ln(&self.pz, l)];
        let q = [ln(&self.qx, l), ln(&self.qy, l), ln(&self.qz, l)];
        let (b, disc, cc) = huge_pretest(r, c, p, q, ln(&self.k, l));
        if !passes(disc) {
            return None;
        }
        Some(root(r, b, disc, cc))
    }

    #[inline(always)]
    fn packet(&self, r: &Pre8, l: usize) -> Option<(f32x8, f32x8)> {
        let c = [bc(&self.cx, l), bc(&self.cy, l), bc(&self.cz, l)];
        let p = [bc(&self.px, l), bc(&self.py, l), bc(&self.pz, l)];
        let q = [bc(&self.qx, l), bc(&self.qy, l), bc(&self.qz, l)];
        let (b, disc, cc) = huge_pretest8(r, c, p, q, bc(&self.k, l));
        if maybe_none(disc) {
            return None;
        }
        let pass = disc.simd_ge(f32x8::ZERO);
        Some((pass, root8(r, b, disc, cc)))
    }

    #[inline(always)]
    fn wide(&self, r: &Pre8) -> Option<(f32x8, f32x8)> {
        let c = [self.cx, self.cy, self.cz];
        let p = [self.px, self.py, self.pz];
        let q = [self.qx, self.qy, self.qz];
        let (b, disc, cc) = huge_pretest8(r, c, p, q, self.k);
        if maybe_none(disc) {
            return None;
        }
        let pass = disc.simd_ge(f32x8::ZERO);
        Some((pass, root8(r, b, disc, cc)))
    }
}

// ---- the loops, shared by both lists ---------------------------------------------------

#[inline(always)]
fn intersect_list<B: Block>(blocks: &[B], r: &Pre, hit: &mut Hit) {
    for blk in blocks {
        for l in 0..blk.n().min(LANES) {
            if let Some(t) = blk.scalar(r, l)
                && t > r.tmin
                && t < hit.t
            {
                hit.t = t;
                hit.prim = blk.id().as_array()[l] as u32;
            }
        }
    }
}

#[inline(always)]
fn occluded_list<B: Block>(blocks: &[B], r: &Pre, tmax: f32) -> bool {
    for blk in blocks {
        for l in 0..blk.n().min(LANES) {
            if let Some(t) = blk.scalar(r, l)
                && t > r.tmin
                && t < tmax
            {
                return true;
            }
        }
    }
    false
}

#[inline(always)]
fn intersect8_list<B: Block>(blocks: &[B], r: &Pre8, hit: &mut Hit8) {
    let (mut best, mut prim) = (hit.t, hit.prim);
    for blk in blocks {
        for l in 0..blk.n().min(LANES) {
            if let Some((pass, t)) = blk.packet(r, l) {
                let take = pass & t.simd_gt(r.tmin) & t.simd_lt(best);
                best = take.select(t, best);
                prim = take.select(i32x8::splat(blk.id().as_array()[l]), prim);
            }
        }
    }
    (hit.t, hit.prim) = (best, prim);
}

#[inline(always)]
fn occluded8_list<B: Block>(
    blocks: &[B],
    r: &Pre8,
    tmax: f32x8,
    blocked: &mut f32x8,
    settled: f32x8,
) {
    for blk in blocks {
        for l in 0..blk.n().min(LANES) {
            if let Some((pass, t)) = blk.packet(r, l) {
                *blocked |= pass & t.simd_gt(r.tmin) & t.simd_lt(tmax);
                if (*blocked | settled).all() {
                    return;
                }
            }
        }
    }
}

#[inline(always)]
fn intersect_wide_list<B: Block>(blocks: &[B], r: &Pre8, hit: &mut Hit) {
    let mut best = f32x8::splat(hit.t);
    let mut prim = i32x8::splat(-1);
    for blk in blocks {
        if let Some((pass, t)) = blk.wide(r) {
            let take = pass & t.simd_gt(r.tmin) & t.simd_lt(best);
            best = take.select(t, best);
            prim = take.select(*blk.id(), prim);
        }
    }
    reduce_closest(best, prim, hit);
}

#[inline(always)]
fn occluded_wide_list<B: Block>(blocks: &[B], r: &Pre8, tmax: f32x8) -> bool {
    blocks.iter().any(|blk| {
        blk.wide(r)
            .is_some_and(|(pass, t)| (pass & t.simd_gt(r.tmin) & t.simd_lt(tmax)).any())
    })
}

/// Folds per-lane closest hits into `hit`: the smallest `t`, ties going to the smallest
/// primitive id (within one list ids grow with the lane and block index, so this is the
/// answer the sequential scalar loop with its strict `<` gives).
pub(crate) fn reduce_closest(best: f32x8, prim: i32x8, hit: &mut Hit) {
    let (ts, ids) = (best.to_array(), prim.to_array());
    // Every lane's t is strictly below the incoming hit.t (the kernels' `t < best`), so a
    // tie can only be between lanes of this reduction, never with the incoming hit.
    for (t, id) in ts.into_iter().zip(ids) {
        if id < 0 {
            continue;
        }
        let id = id as u32;
        if t < hit.t || (t == hit.t && id < hit.prim) {
            hit.t = t;
            hit.prim = id;
        }
    }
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
    pub fn push_f64(&mut self, centre: DVec3, radius: f64, hint: DVec3) -> usize {
        let i = self.centres.len();
        let c = centre.as_vec3();
        let r = radius as f32;
        let id = i as i32;
        match huge_anchor(centre, radius, hint) {
            Some((p, q, k)) => {
                let blk = match self.huge.last_mut() {
                    Some(b) if b.n < LANES => b,
                    _ => {
                        let z = f32x8::ZERO;
                        self.huge.push(Huge {
                            cx: z,
                            cy: z,
                            cz: z,
                            px: z,
                            py: z,
                            pz: z,
                            qx: z,
                            qy: z,
                            qz: z,
                            k: f32x8::splat(f32::INFINITY),
                            id: i32x8::splat(-1),
                            n: 0,
                        });
                        self.huge.last_mut().expect("pushed above")
                    }
                };
                let l = blk.n;
                for (v, x) in [
                    (&mut blk.cx, c.x),
                    (&mut blk.cy, c.y),
                    (&mut blk.cz, c.z),
                    (&mut blk.px, p.x),
                    (&mut blk.py, p.y),
                    (&mut blk.pz, p.z),
                    (&mut blk.qx, q.x),
                    (&mut blk.qy, q.y),
                    (&mut blk.qz, q.z),
                    (&mut blk.k, k),
                ] {
                    v.as_mut_array()[l] = x;
                }
                blk.id.as_mut_array()[l] = id;
                blk.n += 1;
                self.anchors.push(Anchor::Surface);
                self.anchor_points.push(p);
            }
            None => {
                let blk = match self.compact.last_mut() {
                    Some(b) if b.n < LANES => b,
                    _ => {
                        let z = f32x8::ZERO;
                        self.compact.push(Compact {
                            cx: z,
                            cy: z,
                            cz: z,
                            r2: f32x8::splat(f32::NEG_INFINITY),
                            id: i32x8::splat(-1),
                            n: 0,
                        });
                        self.compact.last_mut().expect("pushed above")
                    }
                };
                let l = blk.n;
                let r2 = if r > 0.0 { r * r } else { f32::NEG_INFINITY };
                for (v, x) in [
                    (&mut blk.cx, c.x),
                    (&mut blk.cy, c.y),
                    (&mut blk.cz, c.z),
                    (&mut blk.r2, r2),
                ] {
                    v.as_mut_array()[l] = x;
                }
                blk.id.as_mut_array()[l] = id;
                blk.n += 1;
                self.anchors.push(Anchor::Centre);
                self.anchor_points.push(c);
            }
        }
        self.centres.push(c);
        self.radii.push(r);
        i
    }

    // ---- one ray ------------------------------------------------------------------------

    /// Closest hit of `ray` among the spheres, updating `hit` if closer than `hit.t`
    /// (which acts as the upper bound). Sphere `i` is reported as id `i` (spheres come first
    /// in a [`crate::Geometry`]).
    #[inline]
    pub fn intersect(&self, ray: &Ray, hit: &mut Hit) {
        let r = Pre::new(ray);
        intersect_list(&self.compact, &r, hit);
        intersect_list(&self.huge, &r, hit);
    }

    /// Whether any sphere is hit in `(tmin, tmax)`; stops at the first one found.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray);
        occluded_list(&self.compact, &r, ray.tmax) || occluded_list(&self.huge, &r, ray.tmax)
    }

    // ---- a packet of 8 rays, one sphere at a time ------------------------------------

    /// Closest hits of eight rays: each sphere is broadcast to all lanes; a sphere is
    /// skipped as soon as no lane passes the pre-test.
    #[inline]
    pub fn intersect8(&self, rays: &Ray8, hit: &mut Hit8) {
        let r = Pre8::new(rays);
        intersect8_list(&self.compact, &r, hit);
        intersect8_list(&self.huge, &r, hit);
    }

    /// Adds to `blocked` the lanes that hit a sphere in `(tmin, tmax)`; returns as soon as
    /// every lane is either blocked or in `settled` (inactive, or an empty interval).
    #[inline]
    pub fn occluded8(&self, rays: &Ray8, blocked: &mut f32x8, settled: f32x8) {
        if (*blocked | settled).all() {
            return;
        }
        let r = Pre8::new(rays);
        occluded8_list(&self.compact, &r, rays.tmax, blocked, settled);
        if (*blocked | settled).all() {
            return;
        }
        occluded8_list(&self.huge, &r, rays.tmax, blocked, settled);
    }

    // ---- one ray against 8 spheres at a time ("SoA primitives") ----------------------

    /// Closest hit of one ray, testing a block of eight spheres per step.
    #[inline]
    pub fn intersect_wide(&self, ray: &Ray, hit: &mut Hit) {
        let r = Pre::new(ray).splat();
        intersect_wide_list(&self.compact, &r, hit);
        intersect_wide_list(&self.huge, &r, hit);
    }

    /// Whether any sphere is hit in `(tmin, tmax)`, eight spheres per step.
    #[inline]
    pub fn occluded_wide(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray).splat();
        let tmax = f32x8::splat(ray.tmax);
        occluded_wide_list(&self.compact, &r, tmax) || occluded_wide_list(&self.huge, &r, tmax)
    }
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
