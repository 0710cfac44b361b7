//! Infinite planes: storage and intersection, scalar and 8-wide.
//!
//! A plane is a point `p` on it and a unit normal `n`. The ray meets it at
//! `t = n·(p - o) / n·d`. The point form (rather than `n·x = dist`) keeps `p - o` exact-ish
//! for geometry far from the origin. A ray with `(n·d)² <= 2^-42 · d·d` counts as parallel
//! and never hits (see [`PARALLEL_EPS2`]); a zero normal gives `0/0` and never hits either.

use glam::Vec3;
use wide::{f32x8, i32x8};

use crate::math::{PARALLEL_EPS2, bc, dot3, dot3x8, ln};
use crate::ray::{Hit, Hit8, LANES, Ray, Ray8};
use crate::sphere::reduce_closest;

#[derive(Clone, Copy, Debug)]
struct Chunk {
    px: f32x8,
    py: f32x8,
    pz: f32x8,
    nx: f32x8,
    ny: f32x8,
    nz: f32x8,
}

/// A list of planes.
#[derive(Clone, Debug, Default)]
pub struct Planes {
    chunks: Vec<Chunk>,
    len: usize,
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
}

struct Pre {
    ox: f32,
    oy: f32,
    oz: f32,
    dx: f32,
    dy: f32,
    dz: f32,
    /// `PARALLEL_EPS2 * d·d`: the squared `n·d` at or below which the ray is parallel.
    par: f32,
    tmin: f32,
}

impl Pre {
    fn new(r: &Ray) -> Self {
        let (o, d) = (r.origin, r.dir);
        Pre {
            ox: o.x,
            oy: o.y,
            oz: o.z,
            dx: d.x,
            dy: d.y,
            dz: d.z,
            par: PARALLEL_EPS2 * dot3(d.x, d.y, d.z, d.x, d.y, d.z),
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
            par: s(self.par),
            tmin: s(self.tmin),
        }
    }
}

struct Pre8 {
    ox: f32x8,
    oy: f32x8,
    oz: f32x8,
    dx: f32x8,
    dy: f32x8,
    dz: f32x8,
    par: f32x8,
    tmin: f32x8,
}

impl Pre8 {
    // Inlined: as a call it would return its nine registers through memory, once per
    // packet and kernel.
    #[inline(always)]
    fn new(r: &Ray8) -> Self {
        let a = dot3x8(r.dx, r.dy, r.dz, r.dx, r.dy, r.dz);
        Pre8 {
            ox: r.ox,
            oy: r.oy,
            oz: r.oz,
            dx: r.dx,
            dy: r.dy,
            dz: r.dz,
            par: f32x8::splat(PARALLEL_EPS2) * a,
            // Inactive lanes: NaN fails every `t > tmin`.
            tmin: r.active.select(r.tmin, f32x8::splat(f32::NAN)),
        }
    }
}

/// `t` of the hit, or NaN when the ray is parallel (or the plane degenerate).
#[inline(always)]
fn plane_t(r: &Pre, p: [f32; 3], n: [f32; 3]) -> f32 {
    let denom = dot3(n[0], n[1], n[2], r.dx, r.dy, r.dz);
    let num = dot3(n[0], n[1], n[2], p[0] - r.ox, p[1] - r.oy, p[2] - r.oz);
    if denom * denom > r.par {
        num / denom
    } else {
        f32::NAN
    }
}

#[inline(always)]
fn plane_t8(r: &Pre8, p: [f32x8; 3], n: [f32x8; 3]) -> f32x8 {
    let denom = dot3x8(n[0], n[1], n[2], r.dx, r.dy, r.dz);
    let num = dot3x8(n[0], n[1], n[2], p[0] - r.ox, p[1] - r.oy, p[2] - r.oz);
    (denom * denom)
        .simd_gt(r.par)
        .select(num / denom, f32x8::splat(f32::NAN))
}

impl Planes {
    pub fn new() -> Self {
        Self::default()
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    #[inline]
    pub fn point(&self, i: usize) -> Vec3 {
        self.points[i]
    }

    #[inline]
    pub fn normal(&self, i: usize) -> Vec3 {
        self.normals[i]
    }

    /// Adds the plane through `point` with unit normal `normal`, returns its index. The
    /// caller normalises and validates; a zero normal is stored but never hit.
    pub fn push(&mut self, point: Vec3, normal: Vec3) -> usize {
        let i = self.len;
        if i.is_multiple_of(LANES) {
            let z = f32x8::ZERO;
            // Padding lanes have n = 0: 0/0 is NaN, never a hit.
            self.chunks.push(Chunk {
                px: z,
                py: z,
                pz: z,
                nx: z,
                ny: z,
                nz: z,
            });
        }
        let ch = self.chunks.last_mut().expect("pushed above");
        let l = i % LANES;
        for (v, x) in [
            (&mut ch.px, point.x),
            (&mut ch.py, point.y),
            (&mut ch.pz, point.z),
            (&mut ch.nx, normal.x),
            (&mut ch.ny, normal.y),
            (&mut ch.nz, normal.z),
        ] {
            v.as_mut_array()[l] = x;
        }
        self.points.push(point);
        self.normals.push(normal);
        self.len += 1;
        i
    }

    #[inline(always)]
    fn live(&self, j: usize) -> usize {
        (self.len - j * LANES).min(LANES)
    }

    /// Closest hit among the planes, updating `hit` if closer than `hit.t`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, hit: &mut Hit, id_base: u32) {
        let r = Pre::new(ray);
        for (j, ch) in self.chunks.iter().enumerate() {
            for l in 0..self.live(j).min(LANES) {
                let p = [ln(&ch.px, l), ln(&ch.py, l), ln(&ch.pz, l)];
                let n = [ln(&ch.nx, l), ln(&ch.ny, l), ln(&ch.nz, l)];
                let t = plane_t(&r, p, n);
                if t > r.tmin && t < hit.t {
                    hit.t = t;
                    hit.prim = id_base + (j * LANES + l) as u32;
                }
            }
        }
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray);
        for (j, ch) in self.chunks.iter().enumerate() {
            for l in 0..self.live(j).min(LANES) {
                let p = [ln(&ch.px, l), ln(&ch.py, l), ln(&ch.pz, l)];
                let n = [ln(&ch.nx, l), ln(&ch.ny, l), ln(&ch.nz, l)];
                let t = plane_t(&r, p, n);
                if t > r.tmin && t < ray.tmax {
                    return true;
                }
            }
        }
        false
    }

    #[inline]
    pub fn intersect8(&self, rays: &Ray8, hit: &mut Hit8, id_base: u32) {
        let r = Pre8::new(rays);
        for (j, ch) in self.chunks.iter().enumerate() {
            for l in 0..self.live(j).min(LANES) {
                let p = [bc(&ch.px, l), bc(&ch.py, l), bc(&ch.pz, l)];
                let n = [bc(&ch.nx, l), bc(&ch.ny, l), bc(&ch.nz, l)];
                let t = plane_t8(&r, p, n);
                let take = t.simd_gt(r.tmin) & t.simd_lt(hit.t);
                hit.t = take.select(t, hit.t);
                let id = i32x8::splat((id_base as usize + j * LANES + l) as i32);
                hit.prim = take.select(id, hit.prim);
            }
        }
    }

    #[inline]
    pub fn occluded8(&self, rays: &Ray8, blocked: &mut f32x8, settled: f32x8) {
        let r = Pre8::new(rays);
        for (j, ch) in self.chunks.iter().enumerate() {
            if (*blocked | settled).all() {
                return;
            }
            for l in 0..self.live(j).min(LANES) {
                let p = [bc(&ch.px, l), bc(&ch.py, l), bc(&ch.pz, l)];
                let n = [bc(&ch.nx, l), bc(&ch.ny, l), bc(&ch.nz, l)];
                let t = plane_t8(&r, p, n);
                *blocked |= t.simd_gt(r.tmin) & t.simd_lt(rays.tmax);
            }
        }
    }

    #[inline]
    pub fn intersect_wide(&self, ray: &Ray, hit: &mut Hit, id_base: u32) {
        let r = Pre::new(ray).splat();
        let mut best = f32x8::splat(hit.t);
        let mut prim = i32x8::splat(-1);
        let lane_ids = i32x8::new([0, 1, 2, 3, 4, 5, 6, 7]);
        for (j, ch) in self.chunks.iter().enumerate() {
            let t = plane_t8(&r, [ch.px, ch.py, ch.pz], [ch.nx, ch.ny, ch.nz]);
            let take = t.simd_gt(r.tmin) & t.simd_lt(best);
            best = take.select(t, best);
            let ids = lane_ids + i32x8::splat((id_base as usize + j * LANES) as i32);
            prim = take.select(ids, prim);
        }
        reduce_closest(best, prim, hit);
    }

    #[inline]
    pub fn occluded_wide(&self, ray: &Ray) -> bool {
        let r = Pre::new(ray).splat();
        let tmax = f32x8::splat(ray.tmax);
        self.chunks.iter().any(|ch| {
            let t = plane_t8(&r, [ch.px, ch.py, ch.pz], [ch.nx, ch.ny, ch.nz]);
            (t.simd_gt(r.tmin) & t.simd_lt(tmax)).any()
        })
    }
}
