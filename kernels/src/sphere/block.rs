//! Spheres in blocks of eight, structure of arrays, and the loops over a list of blocks for
//! each layout: the scalar test of one lane, the packet test of one lane broadcast to eight
//! rays, and the wide test of one ray against all eight lanes.

use glam::Vec3;
use wide::{f32x8, i32x8};

use super::math::{
    Pre, Pre8, compact_b, compact_b8, compact_c, compact_c8, compact_pretest, compact_pretest8,
    huge_pretest, huge_pretest8, maybe_none, passes, root, root8,
};
use crate::bvh::Item;
use crate::math::{bc, ln};
use crate::ray::{Hit, Hit8, LANES};

/// Eight compact spheres in structure-of-arrays form (Embree's "SoA primitives" block).
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
pub(crate) struct Compact {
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
    pub(crate) fn push(blocks: &mut Vec<Compact>, id: i32, c: Vec3, r2: f32) {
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

    /// One block holding `items` (at most eight), e.g. a hierarchy's leaf.
    pub(crate) fn leaf(items: &[Item]) -> Compact {
        assert!(items.len() <= LANES, "a leaf holds at most {LANES} spheres");
        let mut blocks = Vec::with_capacity(1);
        for it in items {
            Compact::push(&mut blocks, it.id, it.centre, it.r2);
        }
        blocks.pop().expect("a leaf holds at least one sphere")
    }

    /// The spheres of a block: (id, centre, r²).
    pub(crate) fn spheres(&self) -> impl Iterator<Item = (i32, Vec3, f32)> + '_ {
        (0..self.n).map(|l| {
            let c = Vec3::new(ln(&self.cx, l), ln(&self.cy, l), ln(&self.cz, l));
            (self.id.as_array()[l], c, ln(&self.r2, l))
        })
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

pub(crate) trait Block {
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

// ---- the tie rule ------------------------------------------------------------------------

/// Whether a hit at `t` on primitive `id` beats the best so far (`best`, `prim`, with
/// `prim` -1 for none): it is closer, or exactly as close with a smaller id. The rule
/// makes the answer independent of the order primitives are visited in, which a
/// hierarchy's traversal order changes. "None yet" never loses a tie, so a hit exactly at
/// `tmax` stays outside the interval.
#[inline(always)]
pub(crate) fn beats(t: f32, id: i32, best: f32, prim: i32) -> bool {
    t < best || (t == best && id < prim)
}

/// [`beats`] for a list searched in increasing id order before anything else (`FIRST`):
/// a tie can then only be with a smaller id already taken, so the strict `<` alone
/// applies the rule, and the packet kernel's hot loop saves the id compare.
#[inline(always)]
fn takes<const FIRST: bool>(t: f32, id: i32, best: f32, prim: i32) -> bool {
    if FIRST {
        t < best
    } else {
        beats(t, id, best, prim)
    }
}

/// [`takes`], lane by lane.
#[inline(always)]
fn takes8<const FIRST: bool>(t: f32x8, id: i32x8, best: f32x8, prim: i32x8) -> f32x8 {
    if FIRST {
        t.simd_lt(best)
    } else {
        beats8(t, id, best, prim)
    }
}

/// [`beats`], lane by lane.
#[inline(always)]
pub(crate) fn beats8(t: f32x8, id: i32x8, best: f32x8, prim: i32x8) -> f32x8 {
    let smaller_id: f32x8 = wide::bytemuck::cast(id.simd_lt(prim));
    t.simd_lt(best) | (t.simd_eq(best) & smaller_id)
}

// ---- one block, in each layout (a hierarchy's leaf, or one step of a list) --------------

/// The closest hit of one ray among a block's spheres, lane by lane, into `hit`.
#[inline(always)]
pub(crate) fn block_intersect<const FIRST: bool, B: Block>(blk: &B, r: &Pre, hit: &mut Hit) {
    for l in 0..blk.n().min(LANES) {
        if let Some(t) = blk.scalar(r, l) {
            let id = blk.id().as_array()[l];
            if t > r.tmin && takes::<FIRST>(t, id, hit.t, hit.prim as i32) {
                hit.t = t;
                hit.prim = id as u32;
            }
        }
    }
}

/// Whether one ray hits any of a block's spheres in `(tmin, tmax)`.
#[inline(always)]
pub(crate) fn block_occluded<B: Block>(blk: &B, r: &Pre, tmax: f32) -> bool {
    (0..blk.n().min(LANES)).any(|l| blk.scalar(r, l).is_some_and(|t| t > r.tmin && t < tmax))
}

/// The closest hits of eight rays among a block's spheres, one sphere broadcast at a time.
#[inline(always)]
pub(crate) fn block_intersect8<const FIRST: bool, B: Block>(
    blk: &B,
    r: &Pre8,
    best: &mut f32x8,
    prim: &mut i32x8,
) {
    for l in 0..blk.n().min(LANES) {
        if let Some((pass, t)) = blk.packet(r, l) {
            let id = i32x8::splat(blk.id().as_array()[l]);
            let take = pass & t.simd_gt(r.tmin) & takes8::<FIRST>(t, id, *best, *prim);
            *best = take.select(t, *best);
            *prim = take.select(id, *prim);
        }
    }
}

/// Adds to `blocked` the lanes that hit one of a block's spheres in `(tmin, tmax)`;
/// returns whether every lane is then blocked or settled.
#[inline(always)]
pub(crate) fn block_occluded8<B: Block>(
    blk: &B,
    r: &Pre8,
    tmax: f32x8,
    blocked: &mut f32x8,
    settled: f32x8,
) -> bool {
    for l in 0..blk.n().min(LANES) {
        if let Some((pass, t)) = blk.packet(r, l) {
            *blocked |= pass & t.simd_gt(r.tmin) & t.simd_lt(tmax);
            if (*blocked | settled).all() {
                return true;
            }
        }
    }
    false
}

/// One ray against all eight of a block's spheres at once; per-lane bests in `best`,
/// `prim`, folded by [`reduce_closest`] afterwards. Returns whether any lane improved.
#[inline(always)]
pub(crate) fn block_intersect_wide<const FIRST: bool, B: Block>(
    blk: &B,
    r: &Pre8,
    best: &mut f32x8,
    prim: &mut i32x8,
) -> bool {
    let Some((pass, t)) = blk.wide(r) else {
        return false;
    };
    let take = pass & t.simd_gt(r.tmin) & takes8::<FIRST>(t, *blk.id(), *best, *prim);
    *best = take.select(t, *best);
    *prim = take.select(*blk.id(), *prim);
    take.any()
}

/// Whether one ray hits any of a block's spheres in `(tmin, tmax)`, all eight at once.
#[inline(always)]
pub(crate) fn block_occluded_wide<B: Block>(blk: &B, r: &Pre8, tmax: f32x8) -> bool {
    blk.wide(r)
        .is_some_and(|(pass, t)| (pass & t.simd_gt(r.tmin) & t.simd_lt(tmax)).any())
}

// ---- the loops over a list of blocks ------------------------------------------------------

#[inline(always)]
pub(super) fn intersect_list<const FIRST: bool, B: Block>(blocks: &[B], r: &Pre, hit: &mut Hit) {
    for blk in blocks {
        block_intersect::<FIRST, B>(blk, r, hit);
    }
}

#[inline(always)]
pub(super) fn occluded_list<B: Block>(blocks: &[B], r: &Pre, tmax: f32) -> bool {
    blocks.iter().any(|blk| block_occluded(blk, r, tmax))
}

#[inline(always)]
pub(super) fn intersect8_list<const FIRST: bool, B: Block>(blocks: &[B], r: &Pre8, hit: &mut Hit8) {
    let (mut best, mut prim) = (hit.t, hit.prim);
    for blk in blocks {
        block_intersect8::<FIRST, B>(blk, r, &mut best, &mut prim);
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
        if block_occluded8(blk, r, tmax, blocked, settled) {
            return;
        }
    }
}

#[inline(always)]
pub(super) fn intersect_wide_list<const FIRST: bool, B: Block>(
    blocks: &[B],
    r: &Pre8,
    hit: &mut Hit,
) {
    let mut best = f32x8::splat(hit.t);
    let mut prim = i32x8::splat(hit.prim as i32);
    for blk in blocks {
        block_intersect_wide::<FIRST, B>(blk, r, &mut best, &mut prim);
    }
    reduce_closest(best, prim, hit);
}

#[inline(always)]
pub(super) fn occluded_wide_list<B: Block>(blocks: &[B], r: &Pre8, tmax: f32x8) -> bool {
    blocks.iter().any(|blk| block_occluded_wide(blk, r, tmax))
}

/// Folds per-lane closest hits into `hit` by the tie rule ([`beats`]): the smallest `t`,
/// ties going to the smallest primitive id. Lanes that took nothing hold `hit` itself.
#[inline(always)]
pub(crate) fn reduce_closest(best: f32x8, prim: i32x8, hit: &mut Hit) {
    let [t0, t1, t2, t3, t4, t5, t6, t7] = best.to_array();
    let m = |x: f32, y: f32| if x < y || y.is_nan() { x } else { y };
    let t = m(m(m(t0, t1), m(t2, t3)), m(m(t4, t5), m(t6, t7)));
    // Among the lanes at that t holding a hit, the smallest id (i32::MAX if none).
    let at_t: i32x8 = wide::bytemuck::cast(best.simd_eq(f32x8::splat(t)));
    let candidates = (at_t & !prim.simd_lt(i32x8::ZERO)).select(prim, i32x8::splat(i32::MAX));
    let id = candidates.reduce_min();
    if id != i32::MAX && beats(t, id, hit.t, hit.prim as i32) {
        hit.t = t;
        hit.prim = id as u32;
    }
}
