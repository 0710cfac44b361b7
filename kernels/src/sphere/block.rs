//! Spheres in blocks of eight, structure of arrays, and the loops over a list of blocks for
//! each layout: the scalar test of one lane, the packet test of one lane broadcast to eight
//! rays, and the wide test of one ray against all eight lanes.

use glam::Vec3;
use wide::{f32x8, i32x8};

use super::math::{
    Pre, Pre8, compact_b, compact_b8, compact_c, compact_c8, compact_pretest, compact_pretest8,
    huge_pretest, huge_pretest8, maybe_none, passes, root, root8,
};
use crate::math::{bc, ln};
use crate::ray::{Hit, Hit8, LANES};

/// Eight compact spheres in structure-of-arrays form (Embree's "SoA primitives" block).
#[derive(Clone, Copy, Debug)]
pub(super) struct Compact {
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
pub(super) struct Huge {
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

/// A block whose last lane is taken, or none, gets a new block behind it.
fn free_block<B>(blocks: &mut Vec<B>, full: impl Fn(&B) -> bool, empty: impl Fn() -> B) -> &mut B {
    if blocks.last().is_none_or(full) {
        blocks.push(empty());
    }
    blocks.last_mut().expect("pushed above")
}

impl Compact {
    /// Stores sphere `id` (centre `c`, squared radius `r2`) in the next free lane.
    pub(super) fn push(blocks: &mut Vec<Compact>, id: i32, c: Vec3, r2: f32) {
        let z = f32x8::ZERO;
        let blk = free_block(
            blocks,
            |b| b.n == LANES,
            || Compact {
                cx: z,
                cy: z,
                cz: z,
                r2: f32x8::splat(f32::NEG_INFINITY),
                id: i32x8::splat(-1),
                n: 0,
            },
        );
        let l = blk.n;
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
    }
}

impl Huge {
    /// Stores sphere `id` (centre `c`, anchor `p`, antipode `q`, constant `k`) in the next
    /// free lane.
    pub(super) fn push(blocks: &mut Vec<Huge>, id: i32, c: Vec3, p: Vec3, q: Vec3, k: f32) {
        let z = f32x8::ZERO;
        let blk = free_block(
            blocks,
            |b| b.n == LANES,
            || Huge {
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
            },
        );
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
    }
}

// ---------------------------------------------------------------------------------------
// Per block: the scalar test of lane l, the packet test of lane l broadcast to eight rays,
// and the wide test of one ray against all eight lanes. `None` = no lane passed the pre-test.
// ---------------------------------------------------------------------------------------

pub(super) trait Block {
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
pub(super) fn intersect_list<B: Block>(blocks: &[B], r: &Pre, hit: &mut Hit) {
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
pub(super) fn occluded_list<B: Block>(blocks: &[B], r: &Pre, tmax: f32) -> bool {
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
pub(super) fn intersect8_list<B: Block>(blocks: &[B], r: &Pre8, hit: &mut Hit8) {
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
pub(super) fn occluded8_list<B: Block>(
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
pub(super) fn intersect_wide_list<B: Block>(blocks: &[B], r: &Pre8, hit: &mut Hit) {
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
pub(super) fn occluded_wide_list<B: Block>(blocks: &[B], r: &Pre8, tmax: f32x8) -> bool {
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
