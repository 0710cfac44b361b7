//! Traversal in every layout: the scalar reference (one ray, one child box at a time),
//! single-ray traversal over wide nodes (one ray against eight child boxes at once, for
//! incoherent rays; see [`super::walk`]), and packet traversal (eight rays against one
//! child box at a time, descending while any lane's interval meets the box). Only a packet
//! whose rays point into one octant is traversed as a packet; it hands a child over to
//! single-ray walks, two lanes at a time, once at most [`SWITCH`] of its lanes meet it, as
//! Embree's hybrid traversal does: coherent packets (camera rays, shadow rays towards one
//! light) stay packets, divergent ones stop paying eight lanes for one.
//!
//! Every layout visits children nearest first and skips a box that starts beyond the best
//! hit so far (closest hit) or stops at the first hit (any hit). Leaves run the sphere
//! kernels of the same layout, and the tie rule makes the closest hit independent of the
//! visiting order, so all layouts return the flat list's answer bit for bit.

use std::cell::RefCell;

use wide::f32x8;

use super::Bvh;
use super::build::MAX_DEPTH;
use super::node::{EMPTY, LEAF, Node, PacketBox, RayBox};
use super::walk::{Any, Closest};
use crate::ray::{Hit, Hit8, LANES, Ray, Ray8};
use crate::sphere::{
    Compact, Pre, Pre8, block_intersect, block_intersect8, block_occluded, block_occluded8,
};

/// Lanes at or below which a packet leaves a child to single-ray traversal.
const SWITCH: u32 = 4;

thread_local! {
    /// Each thread's traversal stacks (a packet's, and the two its lanes walk with), kept
    /// from query to query rather than set up (and zeroed) for each.
    static STACKS: RefCell<(Stack, Stacks)> =
        RefCell::new((Stack::new(), [Stack::new(), Stack::new()]));
}

/// The stacks of two rays walked together.
type Stacks = [Stack; 2];

/// Runs `f` with this thread's stacks: a packet's, and its lanes' when they walk alone.
#[inline(always)]
fn with_stacks<R>(f: impl FnOnce(&mut Stack, &mut Stacks) -> R) -> R {
    STACKS.with(|s| {
        let (a, b) = &mut *s.borrow_mut();
        f(a, b)
    })
}

/// Pushing up to eight children per level, popping one, bounds a stack by this.
const STACK: usize = (LANES - 1) * MAX_DEPTH + 1;

/// Nodes still to visit, each with the distance at which its box starts.
pub(super) struct Stack {
    node: [u32; STACK],
    key: [f32; STACK],
    pub(super) len: usize,
}

impl Stack {
    pub(crate) fn new() -> Self {
        Stack {
            node: [0; STACK],
            key: [0.0; STACK],
            len: 0,
        }
    }

    #[inline(always)]
    fn start(&mut self, node: u32) {
        self.len = 1;
        (self.node[0], self.key[0]) = (node, f32::NEG_INFINITY);
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, f32)> {
        self.len = self.len.checked_sub(1)?;
        Some((self.node[self.len], self.key[self.len]))
    }

    /// The next node whose box starts at or before `bound`, skipping the others.
    #[inline(always)]
    pub(super) fn pop_within(&mut self, bound: f32) -> Option<u32> {
        while let Some((n, key)) = self.pop() {
            if key <= bound {
                return Some(n);
            }
        }
        None
    }

    /// Pushes `(key, child)` pairs farthest first, so the nearest is popped next.
    #[inline(always)]
    fn push_sorted(&mut self, hits: &mut [(f32, u32)]) {
        sort_far_first(hits);
        self.push_all(hits);
    }

    /// Pushes `(key, child)` pairs in their order (the last is popped first).
    #[inline(always)]
    pub(super) fn push_all(&mut self, hits: &[(f32, u32)]) {
        for &(key, node) in hits {
            (self.node[self.len], self.key[self.len]) = (node, key);
            self.len += 1;
        }
    }
}

/// Sorts `(key, child)` pairs by decreasing key (at most eight: insertion sort).
#[inline(always)]
pub(super) fn sort_far_first(hits: &mut [(f32, u32)]) {
    for i in 1..hits.len() {
        let mut j = i;
        while j > 0 && hits[j - 1].0 < hits[j].0 {
            hits.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// What a popped reference names.
pub(super) enum Visit<'a> {
    Leaf(&'a Compact),
    Inner(&'a Node),
}

impl Bvh {
    #[inline(always)]
    pub(super) fn visit(&self, r: u32) -> Visit<'_> {
        if r & LEAF != 0 {
            Visit::Leaf(&self.leaves[(r & !LEAF) as usize])
        } else {
            Visit::Inner(&self.nodes[r as usize])
        }
    }

    // ---- scalar: the reference ---------------------------------------------------------

    /// Closest hit of one ray among the spheres, into `hit`. Out of line (as is
    /// [`Bvh::occluded`]), so that [`crate::Spheres::intersect`], which calls it, stays small
    /// enough to inline into a one-ray tracer with its flat list's loop.
    #[inline(never)]
    pub(crate) fn intersect(&self, ray: &Ray, r: &Pre, hit: &mut Hit) {
        let rb = RayBox::new(ray, self.origin);
        with_stacks(|st, _| {
            st.start(self.root);
            while let Some((n, key)) = st.pop() {
                if key > hit.t {
                    continue;
                }
                match self.visit(n) {
                    Visit::Leaf(blk) => block_intersect::<false, _>(blk, r, hit),
                    Visit::Inner(node) => {
                        st.push_sorted(&mut scalar_children(&rb, node, hit.t));
                    }
                }
            }
        });
    }

    /// Whether one ray hits a sphere in `(tmin, tmax)`.
    #[inline(never)]
    pub(crate) fn occluded(&self, ray: &Ray, r: &Pre) -> bool {
        let rb = RayBox::new(ray, self.origin);
        with_stacks(|st, _| {
            st.start(self.root);
            while let Some((n, _)) = st.pop() {
                match self.visit(n) {
                    Visit::Leaf(blk) if block_occluded(blk, r, ray.tmax) => return true,
                    Visit::Leaf(_) => {}
                    Visit::Inner(node) => {
                        st.push_sorted(&mut scalar_children(&rb, node, ray.tmax));
                    }
                }
            }
            false
        })
    }

    // ---- one ray against eight boxes -----------------------------------------------------

    /// Closest hit of one ray, eight child boxes and eight spheres per step.
    pub(crate) fn intersect_wide(&self, ray: &Ray, hit: &mut Hit) {
        with_stacks(|_, st| {
            *hit = self
                .walk_one(Closest::new(self, self.root, ray, *hit), &mut st[0])
                .hit(*hit);
        });
    }

    /// Whether one ray hits a sphere in `(tmin, tmax)`, eight boxes and spheres per step.
    pub(crate) fn occluded_wide(&self, ray: &Ray) -> bool {
        with_stacks(|_, st| {
            self.walk_one(Any::new(self, self.root, ray), &mut st[0])
                .blocked
        })
    }

    // ---- packets of eight rays -----------------------------------------------------------

    /// Closest hits of a packet's `lanes`, each walked alone from node `start`.
    fn intersect_lanes(
        &self,
        start: u32,
        rays: &Ray8,
        lanes: u32,
        hit: &mut Hit8,
        st: &mut Stacks,
    ) {
        let prior = *hit;
        self.walk_lanes(
            lanes,
            st,
            |l| Closest::new(self, start, &rays.lane(l), prior.lane(l)),
            |l, w| {
                let h = w.hit(prior.lane(l));
                hit.t.as_mut_array()[l] = h.t;
                hit.prim.as_mut_array()[l] = h.prim as i32;
            },
        );
    }

    /// Adds to `blocked` those of a packet's `lanes` that hit a sphere, each walked alone
    /// from node `start`.
    fn occluded_lanes(
        &self,
        start: u32,
        rays: &Ray8,
        lanes: u32,
        blocked: &mut f32x8,
        st: &mut Stacks,
    ) {
        self.walk_lanes(
            lanes,
            st,
            |l| Any::new(self, start, &rays.lane(l)),
            |l, w| {
                if w.blocked {
                    blocked.as_mut_array()[l] = f32::from_bits(u32::MAX);
                }
            },
        );
    }

    /// Closest hits of a packet, into `hit` (NaN `t` in inactive lanes, as
    /// [`Hit8::none`] gives, keeps them out of every box).
    pub(crate) fn intersect8(&self, rays: &Ray8, r: &Pre8, hit: &mut Hit8) {
        with_stacks(|st, single| {
            if !coherent(rays) {
                self.intersect_lanes(self.root, rays, rays.active_bits(), hit, single);
                return;
            }
            let pb = PacketBox::new(rays, self.origin);
            st.start(self.root);
            while let Some((n, key)) = st.pop() {
                if key > lane_max(hit.t) {
                    continue;
                }
                let node = match self.visit(n) {
                    Visit::Leaf(blk) => {
                        block_intersect8::<false, _>(blk, r, &mut hit.t, &mut hit.prim);
                        continue;
                    }
                    Visit::Inner(node) => node,
                };
                let mut list = ChildList::default();
                for (c, child) in children(node) {
                    match meet(&pb, node, c, hit.t) {
                        Meet::Packet(key) => list.push(key, child),
                        Meet::Alone(lanes) => self.intersect_lanes(child, rays, lanes, hit, single),
                        Meet::None => {}
                    }
                }
                st.push_sorted(&mut list);
            }
        });
    }

    /// Adds to `blocked` the lanes that hit a sphere in `(tmin, tmax)`, leaving out the
    /// `settled` ones (inactive, or an empty interval).
    pub(crate) fn occluded8(&self, rays: &Ray8, r: &Pre8, blocked: &mut f32x8, settled: f32x8) {
        with_stacks(|st, single| {
            if !coherent(rays) {
                let open = !(blocked.to_bitmask() | settled.to_bitmask());
                self.occluded_lanes(self.root, rays, open & 0xff, blocked, single);
                return;
            }
            let pb = PacketBox::new(rays, self.origin);
            let nan = f32x8::splat(f32::NAN);
            st.start(self.root);
            while let Some((n, _)) = st.pop() {
                if (*blocked | settled).all() {
                    return;
                }
                let node = match self.visit(n) {
                    Visit::Leaf(blk) => {
                        block_occluded8(blk, r, rays.tmax, blocked, settled);
                        continue;
                    }
                    Visit::Inner(node) => node,
                };
                // Lanes already decided take no part (a NaN bound meets no box).
                let bound = (*blocked | settled).select(nan, rays.tmax);
                let mut list = ChildList::default();
                for (c, child) in children(node) {
                    match meet(&pb, node, c, bound) {
                        Meet::Packet(key) => list.push(key, child),
                        Meet::Alone(lanes) => {
                            self.occluded_lanes(child, rays, lanes, blocked, single);
                        }
                        Meet::None => {}
                    }
                }
                st.push_sorted(&mut list);
            }
        });
    }
}

/// The slots and references of `node`'s children.
#[inline(always)]
fn children(node: &Node) -> impl Iterator<Item = (usize, u32)> + '_ {
    node.child
        .iter()
        .copied()
        .enumerate()
        .take_while(|&(_, child)| child != EMPTY)
}

/// How a packet meets one child box.
enum Meet {
    /// No lane meets it within its bound.
    None,
    /// At most [`SWITCH`] lanes (these bits) meet it: they go on alone.
    Alone(u32),
    /// More lanes meet it; the packet descends, the nearest lane entering at this distance.
    Packet(f32),
}

/// How the packet meets child `c` of `node` within `(tmin, bound)`.
#[inline(always)]
fn meet(pb: &PacketBox, node: &Node, c: usize, bound: f32x8) -> Meet {
    let (tn, meets) = pb.hit(node, c, bound);
    match meets.to_bitmask() {
        0 => Meet::None,
        lanes if lanes.count_ones() <= SWITCH => Meet::Alone(lanes),
        _ => Meet::Packet(lane_min(meets.select(tn, f32x8::splat(f32::INFINITY)))),
    }
}

/// The children of `node` one ray meets within `(tmin, tmax)`, with their entry distances,
/// one box at a time.
#[inline(always)]
fn scalar_children(rb: &RayBox, node: &Node, tmax: f32) -> ChildList {
    let mut list = ChildList::default();
    for (c, child) in children(node) {
        if let Some(t) = rb.hit(node, c, tmax) {
            list.push(t, child);
        }
    }
    list
}

/// Up to eight `(entry distance, child)` pairs.
#[derive(Default)]
pub(super) struct ChildList {
    hits: [(f32, u32); LANES],
    len: usize,
}

impl ChildList {
    #[inline(always)]
    pub(super) fn push(&mut self, t: f32, child: u32) {
        self.hits[self.len] = (t, child);
        self.len += 1;
    }

    #[inline(always)]
    pub(super) fn pop(&mut self) -> Option<(f32, u32)> {
        self.len = self.len.checked_sub(1)?;
        Some(self.hits[self.len])
    }
}

impl std::ops::Deref for ChildList {
    type Target = [(f32, u32)];
    fn deref(&self) -> &Self::Target {
        &self.hits[..self.len]
    }
}

impl std::ops::DerefMut for ChildList {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.hits[..self.len]
    }
}

/// Whether a packet's active rays all point into one octant, the test for traversing it
/// as a packet at all: rays that do not (random directions, say) share few boxes, and go
/// through single-ray traversal one by one from the root.
#[inline(always)]
fn coherent(rays: &Ray8) -> bool {
    let active = rays.active.to_bitmask();
    [rays.dx, rays.dy, rays.dz].iter().all(|d| {
        let neg = d.to_bitmask() & active;
        neg == 0 || neg == active
    })
}

/// The set bits of `m`, lowest first.
#[inline(always)]
pub(super) fn bits(mut m: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            l
        })
    })
}

/// The largest lane, NaN lanes left out (-inf if all are NaN).
#[inline(always)]
fn lane_max(v: f32x8) -> f32 {
    let a = v.to_array();
    let m = |x: f32, y: f32| if x > y || y.is_nan() { x } else { y };
    let [a0, a1, a2, a3, a4, a5, a6, a7] = a;
    m(m(m(a0, a1), m(a2, a3)), m(m(a4, a5), m(a6, a7))).max(f32::NEG_INFINITY)
}

/// The smallest lane, NaN lanes left out (+inf if all are NaN).
#[inline(always)]
pub(super) fn lane_min(v: f32x8) -> f32 {
    let a = v.to_array();
    let m = |x: f32, y: f32| if x < y || y.is_nan() { x } else { y };
    let [a0, a1, a2, a3, a4, a5, a6, a7] = a;
    m(m(m(a0, a1), m(a2, a3)), m(m(a4, a5), m(a6, a7))).min(f32::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_sorted_pops_nearest_first() {
        let mut st = Stack::new();
        st.push_sorted(&mut [(3.0, 3), (1.0, 1), (2.0, 2), (0.5, 0)]);
        let order: Vec<u32> = std::iter::from_fn(|| st.pop().map(|(n, _)| n)).collect();
        assert_eq!(order, [0, 1, 2, 3]);
    }

    #[test]
    fn bits_lists_set_lanes_in_order() {
        assert_eq!(bits(0b1010_0110).collect::<Vec<_>>(), [1, 2, 5, 7]);
        assert_eq!(bits(0).count(), 0);
    }
}
