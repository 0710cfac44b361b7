//! Single-ray traversal over wide nodes, stepped one visit at a time: one ray against a
//! node's eight child boxes at once, or against a leaf's eight spheres.
//!
//! A ray's walk is a chain of dependent steps (load a node, test its boxes, branch on the
//! result, load the child), so a lone ray leaves most of the core idle while it waits.
//! [`Bvh::walk_lanes`] therefore walks a packet's lanes two at a time, a step of each in
//! turn, so that one ray's loads and box tests overlap the other's; and every child a ray
//! will visit is prefetched as soon as its box is met. Both change only the time a walk
//! takes, never what it finds.

use wide::{f32x8, i32x8};

use super::Bvh;
use super::node::{LEAF, Node, RayBox};
use super::traverse::{ChildList, Stack, Visit, bits, lane_min, sort_far_first};
use crate::ray::{Hit, Ray};
use crate::sphere::{
    Compact, Pre, Pre8, block_intersect_wide, block_occluded_wide, reduce_closest,
};

/// One ray's traversal in progress.
pub(super) trait Walk {
    /// Visits the next node or leaf, then takes the next node from `st`; `false` once
    /// nothing is left to visit.
    fn step(&mut self, bvh: &Bvh, st: &mut Stack) -> bool;
}

/// A closest-hit walk: per-lane bests over all leaves, folded once at the end (`bound` is
/// their minimum, the distance beyond which no box is worth entering).
pub(super) struct Closest {
    r8: Pre8,
    rb: RayBox,
    best: f32x8,
    prim: i32x8,
    bound: f32,
    next: Option<u32>,
}

impl Closest {
    /// A walk of `ray` from node `start`, with `hit` the best found so far.
    #[inline(always)]
    pub(super) fn new(bvh: &Bvh, start: u32, ray: &Ray, hit: Hit) -> Self {
        Closest {
            r8: Pre::new(ray).splat(),
            rb: RayBox::new(ray, bvh.origin),
            best: f32x8::splat(hit.t),
            prim: i32x8::splat(hit.prim as i32),
            bound: hit.t,
            next: Some(start),
        }
    }

    /// `hit` updated with what the walk found.
    #[inline(always)]
    pub(super) fn hit(&self, mut hit: Hit) -> Hit {
        reduce_closest(self.best, self.prim, &mut hit);
        hit
    }
}

impl Walk for Closest {
    #[inline(always)]
    fn step(&mut self, bvh: &Bvh, st: &mut Stack) -> bool {
        let Some(n) = self.next else { return false };
        self.next = match bvh.visit(n) {
            Visit::Leaf(blk) => {
                if block_intersect_wide::<false, _>(blk, &self.r8, &mut self.best, &mut self.prim) {
                    self.bound = lane_min(self.best);
                }
                st.pop_within(self.bound)
            }
            Visit::Inner(node) => bvh
                .descend(&self.rb, node, self.bound, st)
                .or_else(|| st.pop_within(self.bound)),
        };
        true
    }
}

/// An any-hit walk, which stops at the first sphere in `(tmin, tmax)`.
pub(super) struct Any {
    r8: Pre8,
    rb: RayBox,
    tmax: f32,
    next: Option<u32>,
    pub(super) blocked: bool,
}

impl Any {
    #[inline(always)]
    pub(super) fn new(bvh: &Bvh, start: u32, ray: &Ray) -> Self {
        Any {
            r8: Pre::new(ray).splat(),
            rb: RayBox::new(ray, bvh.origin),
            tmax: ray.tmax,
            next: Some(start),
            blocked: false,
        }
    }
}

impl Walk for Any {
    #[inline(always)]
    fn step(&mut self, bvh: &Bvh, st: &mut Stack) -> bool {
        let Some(n) = self.next else { return false };
        self.next = match bvh.visit(n) {
            Visit::Leaf(blk) if block_occluded_wide(blk, &self.r8, f32x8::splat(self.tmax)) => {
                self.blocked = true;
                None
            }
            Visit::Leaf(_) => st.pop_within(f32::INFINITY),
            Visit::Inner(node) => bvh
                .descend(&self.rb, node, self.tmax, st)
                .or_else(|| st.pop_within(f32::INFINITY)),
        };
        true
    }
}

impl Bvh {
    /// Walks the `lanes` (a bit set) two at a time, a step of each in turn: `start` makes
    /// a lane's walk, `end` takes it once it is done.
    #[inline(always)]
    pub(super) fn walk_lanes<W: Walk>(
        &self,
        lanes: u32,
        stacks: &mut [Stack; 2],
        mut start: impl FnMut(usize) -> W,
        mut end: impl FnMut(usize, W),
    ) {
        let [s0, s1] = stacks;
        let mut queue = bits(lanes);
        while let Some(l0) = queue.next() {
            let mut a = start(l0);
            s0.len = 0;
            if let Some(l1) = queue.next() {
                let mut b = start(l1);
                s1.len = 0;
                loop {
                    let busy_a = a.step(self, s0);
                    let busy_b = b.step(self, s1);
                    if !(busy_a || busy_b) {
                        break;
                    }
                }
                end(l1, b);
            } else {
                while a.step(self, s0) {}
            }
            end(l0, a);
        }
    }

    /// One walk on its own, to its end.
    #[inline(always)]
    pub(super) fn walk_one<W: Walk>(&self, mut walk: W, st: &mut Stack) -> W {
        st.len = 0;
        while walk.step(self, st) {}
        walk
    }

    /// One step down for one ray: tests all eight boxes of `node` at once and returns the
    /// nearest child met within `(tmin, tmax)`, pushing the others, farther first, and
    /// prefetching every child met. `None` if it meets none.
    #[inline(always)]
    fn descend(&self, rb: &RayBox, node: &Node, tmax: f32, st: &mut Stack) -> Option<u32> {
        let (tn, meets) = rb.hit8(node, tmax);
        let mut m = meets.to_bitmask() & node.occupied();
        let first = bits(m).next()?;
        m &= m - 1;
        if m == 0 {
            return Some(node.child[first]);
        }
        let second = m.trailing_zeros() as usize;
        m &= m - 1;
        let tn = tn.to_array();
        if m == 0 {
            // Two children, the most common case of several: one compare, no sort.
            let (a, b) = (node.child[first], node.child[second]);
            let (near, far, key) = if tn[second] < tn[first] {
                (b, a, tn[first])
            } else {
                (a, b, tn[second])
            };
            self.prefetch(far);
            st.push_all(&[(key, far)]);
            return Some(near);
        }
        let mut list = ChildList::default();
        for c in bits(m | 1 << first | 1 << second) {
            list.push(tn[c], node.child[c]);
            self.prefetch(node.child[c]);
        }
        sort_far_first(&mut list);
        let (_, nearest) = list.pop()?;
        st.push_all(&list);
        Some(nearest)
    }

    /// Asks for every cache line of node or leaf `r` ahead of its visit.
    #[inline(always)]
    fn prefetch(&self, r: u32) {
        if r & LEAF != 0 {
            prefetch_lines(&self.leaves[(r & !LEAF) as usize]);
        } else {
            prefetch_lines(&self.nodes[r as usize]);
        }
    }
}

/// Prefetches the cache lines `x` spans (a hint, which never faults and changes no result).
#[inline(always)]
fn prefetch_lines<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = (x as *const T).cast::<i8>();
        let mut offset = 0;
        while offset < std::mem::size_of::<T>() {
            // SAFETY: a prefetch reads nothing architecturally and cannot fault; the address
            // lies inside `x` anyway.
            #[allow(unsafe_code)]
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(offset))
            };
            offset += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

// Leaves are cache-line aligned, so a leaf's prefetch touches exactly its own lines.
const _: () = assert!(std::mem::align_of::<Compact>() == 64);
