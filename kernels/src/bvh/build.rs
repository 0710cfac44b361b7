//! Building: a binary tree by the binned surface-area heuristic, collapsed into wide nodes.
//!
//! The binary build bins the primitives' centroids into 16 bins along each axis and takes
//! the plane of least SAH cost, or makes a leaf when that is cheaper and the primitives fit
//! one block. Where the remaining depth budget runs short it splits at the median instead,
//! which halves the count, so no path is deeper than [`MAX_DEPTH`] and the fixed traversal
//! stacks cannot overflow. The collapse then gathers up to eight descendants per wide node,
//! always opening the gathered inner node of largest surface area (Wald et al. 2008).

use glam::{DVec3, Vec3};

use super::node::{LEAF, Node, PAD};
use crate::ray::LANES;
use crate::sphere::Compact;

/// Maximum depth of the binary tree, and so of the wide one.
pub(crate) const MAX_DEPTH: usize = 48;
/// Most spheres in one leaf (one block).
const MAX_LEAF: usize = LANES;
const BINS: usize = 16;
/// Above this many primitives a node is binned along its widest axis only.
const WIDEST_ONLY: usize = 4096;
/// SAH cost of a traversal step, relative to one sphere test.
const TRAVERSAL_COST: f32 = 8.0;

/// A sphere as the builder sees it: its data in the blocks' form and its padded box.
#[derive(Clone, Copy)]
pub(crate) struct Item {
    pub(crate) id: i32,
    pub(crate) centre: Vec3,
    pub(crate) r2: f32,
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Item {
    /// The item for sphere `id` (centre `centre`, squared radius `r2` exactly as the
    /// blocks store them), boxed relative to `origin`; `None` for a sphere nothing can hit
    /// (a non-finite centre, or `r²` not finite and non-negative).
    pub(crate) fn new(id: i32, centre: Vec3, r2: f32, origin: Vec3) -> Option<Item> {
        if !(centre.is_finite() && r2.is_finite() && r2 >= 0.0) {
            return None;
        }
        let c = (centre - origin).as_dvec3();
        let pad = PAD as f64;
        let r = (r2 as f64).sqrt();
        let reach = r * (1.0 + pad) + pad * c.abs().max_element();
        let (lo, hi) = (c - DVec3::splat(reach), c + DVec3::splat(reach));
        Some(Item {
            id,
            centre,
            r2,
            lo: lo.to_array().map(down),
            hi: hi.to_array().map(up),
        })
    }

    fn centroid(&self, a: usize) -> f32 {
        0.5 * self.lo[a] + 0.5 * self.hi[a]
    }
}

/// The largest f32 at or below `x`.
fn down(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x { f.next_down() } else { f }
}

/// The smallest f32 at or above `x`.
fn up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x { f.next_up() } else { f }
}

/// The centre of the box around the spheres' (finite) centres: the point a hierarchy's
/// planes are stored relative to.
pub(crate) fn centre_of(spheres: &[(i32, Vec3, f32)]) -> Vec3 {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &(_, c, _) in spheres.iter().filter(|s| s.1.is_finite()) {
        lo = lo.min(c);
        hi = hi.max(c);
    }
    if lo.cmple(hi).all() {
        0.5 * lo + 0.5 * hi
    } else {
        Vec3::ZERO
    }
}

#[derive(Clone, Copy)]
struct Aabb {
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: [f32::INFINITY; 3],
        hi: [f32::NEG_INFINITY; 3],
    };

    fn grow(&mut self, lo: [f32; 3], hi: [f32; 3]) {
        for a in 0..3 {
            self.lo[a] = self.lo[a].min(lo[a]);
            self.hi[a] = self.hi[a].max(hi[a]);
        }
    }

    fn grow_point(&mut self, p: [f32; 3]) {
        self.grow(p, p);
    }

    /// Half the surface area (the SAH only compares areas).
    fn area(&self) -> f32 {
        let e: [f32; 3] = std::array::from_fn(|a| (self.hi[a] - self.lo[a]).max(0.0));
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }
}

/// A node of the binary tree: a leaf over `items[first..first + count]`, or two children.
struct Binary {
    bounds: Aabb,
    kind: Kind,
}

enum Kind {
    Leaf { first: usize, count: usize },
    Inner { left: usize, right: usize },
}

/// The wide tree: nodes, leaf blocks, and the root reference.
pub(crate) struct Built {
    pub(crate) nodes: Vec<Node>,
    pub(crate) leaves: Vec<Compact>,
    pub(crate) root: u32,
    pub(crate) depth: usize,
}

/// Builds the wide tree over `items` (at least one).
pub(crate) fn build(mut items: Vec<Item>) -> Built {
    let mut b = Builder {
        binary: Vec::with_capacity(2 * items.len()),
    };
    let n = items.len();
    let root = b.split(&mut items, 0, n, 0);
    let mut out = Built {
        nodes: Vec::with_capacity(n / 4 + 1),
        leaves: Vec::with_capacity(n / 2 + 1),
        root: 0,
        depth: 0,
    };
    out.root = b.collapse(root, &items, &mut out, 1);
    out
}

struct Builder {
    binary: Vec<Binary>,
}

impl Builder {
    fn push(&mut self, bounds: Aabb, kind: Kind) -> usize {
        self.binary.push(Binary { bounds, kind });
        self.binary.len() - 1
    }

    /// Builds the subtree over `items[first..first + count]` at `depth`.
    fn split(&mut self, items: &mut [Item], first: usize, count: usize, depth: usize) -> usize {
        let part = &mut items[first..first + count];
        let (mut bounds, mut cbounds) = (Aabb::EMPTY, Aabb::EMPTY);
        for it in part.iter() {
            bounds.grow(it.lo, it.hi);
            cbounds.grow_point(std::array::from_fn(|a| it.centroid(a)));
        }
        if count == 1 {
            return self.push(bounds, Kind::Leaf { first, count });
        }
        let budget_short = depth + ceil_log2(count) + 1 >= MAX_DEPTH;
        let plan = if budget_short {
            None
        } else {
            best_split(part, &bounds, &cbounds)
        };
        let left = match plan {
            Some(p) if count <= MAX_LEAF && count as f32 <= p.cost => None,
            Some(p) => Some(partition(part, p.axis, |c| p.bin_of(c) <= p.bin)),
            None if count <= MAX_LEAF => None,
            None => Some(median(part, &cbounds)),
        };
        let left = match left {
            // A split that leaves one side empty (every centroid in one bin) falls back to
            // the median.
            Some(l) if l == 0 || l == count => Some(median(part, &cbounds)),
            other => other,
        };
        match left {
            None => self.push(bounds, Kind::Leaf { first, count }),
            Some(l) => {
                let left = self.split(items, first, l, depth + 1);
                let right = self.split(items, first + l, count - l, depth + 1);
                self.push(bounds, Kind::Inner { left, right })
            }
        }
    }

    /// Turns binary node `b` into a child reference of the wide tree at wide depth `depth`.
    fn collapse(&self, b: usize, items: &[Item], out: &mut Built, depth: usize) -> u32 {
        out.depth = out.depth.max(depth);
        let (left, right) = match self.binary[b].kind {
            Kind::Leaf { first, count } => {
                out.leaves.push(Compact::leaf(&items[first..first + count]));
                return LEAF | (out.leaves.len() - 1) as u32;
            }
            Kind::Inner { left, right } => (left, right),
        };
        let mut kids = vec![left, right];
        while kids.len() < LANES {
            let widest = (0..kids.len())
                .filter(|&k| matches!(self.binary[kids[k]].kind, Kind::Inner { .. }))
                .max_by(|&i, &j| {
                    let area = |k: usize| self.binary[kids[k]].bounds.area();
                    area(i).total_cmp(&area(j))
                });
            let Some(k) = widest else { break };
            let Kind::Inner { left, right } = self.binary[kids[k]].kind else {
                unreachable!("filtered to inner nodes")
            };
            kids[k] = left;
            kids.push(right);
        }
        let at = out.nodes.len();
        out.nodes.push(Node::EMPTY);
        let mut node = Node::EMPTY;
        for (c, &k) in kids.iter().enumerate() {
            let child = self.collapse(k, items, out, depth + 1);
            let bx = self.binary[k].bounds;
            node.set(c, child, bx.lo, bx.hi);
        }
        out.nodes[at] = node;
        at as u32
    }
}

fn ceil_log2(n: usize) -> usize {
    (usize::BITS - (n.max(1) - 1).leading_zeros()) as usize
}

/// A split plane: along `axis`, bins `0..=bin` go left.
#[derive(Clone, Copy)]
struct Plan {
    axis: usize,
    bin: usize,
    lo: f32,
    scale: f32,
    cost: f32,
}

impl Plan {
    fn bin_of(&self, c: f32) -> usize {
        (((c - self.lo) * self.scale) as usize).min(BINS - 1)
    }
}

/// The binned SAH's cheapest split of `items`, over all three axes; `None` if the
/// centroids do not spread along any axis.
fn best_split(items: &[Item], bounds: &Aabb, cbounds: &Aabb) -> Option<Plan> {
    let mut best: Option<Plan> = None;
    // Large nodes (near the root, where a plane's exact place matters least) bin along the
    // widest axis only, which keeps 10^5 spheres well under 100 ms.
    let extent = |a: usize| cbounds.hi[a] - cbounds.lo[a];
    let widest = [(0..3)
        .max_by(|&a, &b| extent(a).total_cmp(&extent(b)))
        .unwrap_or(0)];
    let axes: &[usize] = if items.len() > WIDEST_ONLY {
        &widest
    } else {
        &[0, 1, 2]
    };
    for &axis in axes {
        let (lo, hi) = (cbounds.lo[axis], cbounds.hi[axis]);
        let extent = hi - lo;
        if extent.is_nan() || extent <= 0.0 {
            continue;
        }
        let scale = BINS as f32 * (1.0 - f32::EPSILON) / extent;
        let mut plan = Plan {
            axis,
            bin: 0,
            lo,
            scale,
            cost: f32::INFINITY,
        };
        let (mut boxes, mut counts) = ([Aabb::EMPTY; BINS], [0usize; BINS]);
        for it in items {
            let k = plan.bin_of(it.centroid(axis));
            boxes[k].grow(it.lo, it.hi);
            counts[k] += 1;
        }
        // Sweep from the right for the right sides' areas and counts.
        let mut right = [(0.0f32, 0usize); BINS];
        let (mut acc, mut n) = (Aabb::EMPTY, 0);
        for k in (1..BINS).rev() {
            acc.grow(boxes[k].lo, boxes[k].hi);
            n += counts[k];
            right[k] = (acc.area(), n);
        }
        let (mut acc, mut n) = (Aabb::EMPTY, 0);
        let whole = bounds.area().max(f32::MIN_POSITIVE);
        for k in 0..BINS - 1 {
            acc.grow(boxes[k].lo, boxes[k].hi);
            n += counts[k];
            let (ra, rn) = right[k + 1];
            if n == 0 || rn == 0 {
                continue;
            }
            let cost = TRAVERSAL_COST + (acc.area() * n as f32 + ra * rn as f32) / whole;
            if cost < plan.cost {
                (plan.bin, plan.cost) = (k, cost);
            }
        }
        if plan.cost < best.map_or(f32::INFINITY, |b| b.cost) {
            best = Some(plan);
        }
    }
    best
}

/// Moves the items whose centroid on `axis` satisfies `left` to the front; returns how
/// many there are.
fn partition(items: &mut [Item], axis: usize, left: impl Fn(f32) -> bool) -> usize {
    let mut l = 0;
    for i in 0..items.len() {
        if left(items[i].centroid(axis)) {
            items.swap(i, l);
            l += 1;
        }
    }
    l
}

/// Splits at the median centroid along the widest axis of the centroids (by id when they
/// coincide); returns the size of the left half.
fn median(items: &mut [Item], cbounds: &Aabb) -> usize {
    let extent = |a: usize| cbounds.hi[a] - cbounds.lo[a];
    let axis = (0..3)
        .max_by(|&a, &b| extent(a).total_cmp(&extent(b)))
        .unwrap_or(0);
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |x, y| {
        x.centroid(axis)
            .total_cmp(&y.centroid(axis))
            .then(x.id.cmp(&y.id))
    });
    mid
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::node::EMPTY;

    /// Spheres on a jittered grid, plus a cluster sharing one centre.
    fn items(n: usize) -> Vec<Item> {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n)
            .map(|i| {
                let c = if i % 10 == 0 {
                    Vec3::splat(1.0)
                } else {
                    Vec3::new(rnd(), rnd(), rnd()) * 20.0 - 10.0
                };
                Item::new(i as i32, c, 0.01 + 0.1 * rnd(), Vec3::ZERO).expect("valid")
            })
            .collect()
    }

    /// Walks the tree: every sphere in exactly one leaf, every child's box inside its
    /// parent's, no path deeper than `MAX_DEPTH`.
    fn check(built: &Built, n: usize) {
        let mut seen = vec![0u32; n];
        let mut todo = vec![(built.root, 1usize, None::<([f32; 3], [f32; 3])>)];
        while let Some((r, depth, parent)) = todo.pop() {
            assert!(depth <= MAX_DEPTH);
            if r & LEAF != 0 {
                for (id, c, r2) in built.leaves[(r & !LEAF) as usize].spheres() {
                    seen[id as usize] += 1;
                    if let Some((lo, hi)) = parent {
                        let reach = r2.sqrt();
                        for a in 0..3 {
                            assert!(lo[a] <= c[a] - reach && c[a] + reach <= hi[a]);
                        }
                    }
                }
                continue;
            }
            let node = &built.nodes[r as usize];
            for c in 0..LANES {
                if node.child[c] == EMPTY {
                    continue;
                }
                let lo: [f32; 3] = std::array::from_fn(|a| node.planes[a].as_array()[c]);
                let hi: [f32; 3] = std::array::from_fn(|a| node.planes[a + 3].as_array()[c]);
                if let Some((plo, phi)) = parent {
                    for a in 0..3 {
                        assert!(plo[a] <= lo[a] && hi[a] <= phi[a]);
                    }
                }
                todo.push((node.child[c], depth + 1, Some((lo, hi))));
            }
        }
        assert!(
            seen.iter().all(|&k| k == 1),
            "a sphere is in no leaf or in two"
        );
    }

    #[test]
    fn every_sphere_lands_in_one_leaf_inside_its_ancestors_boxes() {
        for n in [1, 2, 8, 9, 100, 5_000] {
            check(&build(items(n)), n);
        }
    }

    #[test]
    fn spheres_sharing_one_centre_split_by_median() {
        let same: Vec<Item> = (0..1000)
            .map(|i| Item::new(i, Vec3::ONE, 0.25, Vec3::ZERO).expect("valid"))
            .collect();
        let built = build(same);
        check(&built, 1000);
        assert!(built.leaves.len() >= 1000 / LANES);
    }
}
