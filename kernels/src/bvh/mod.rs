//! A bounding volume hierarchy over the compact spheres, so that a ray's cost grows like
//! `log N` rather than `N`.
//!
//! * **Build** ([`build`]): binned SAH, then collapsed into wide nodes of up to eight
//!   children whose boxes are stored as structure of arrays ([`node`]), so one ray meets
//!   all eight boxes in one SIMD step. Leaves are blocks of up to eight spheres in the flat
//!   list's layout, tested by the same kernels.
//! * **Traversal** ([`traverse`]): scalar (the reference), single-ray over wide nodes
//!   ([`walk`]), and packets that hand divergent lanes over to single-ray walks.
//! * **Same answers as the flat list**: boxes are padded beyond the sphere kernels'
//!   rounding (see [`node`]), so no sphere the flat list would hit is ever skipped, and the
//!   tie rule (closest `t`, then smallest id) makes the result independent of the order
//!   leaves are visited in.
//!
//! Huge (surface-anchored) spheres stay in a flat list beside the hierarchy, as planes do:
//! their boxes would cover the scene.

mod build;
mod node;
mod traverse;
mod walk;

pub(crate) use build::Item;

use glam::Vec3;

use crate::sphere::Compact;
use node::Node;

/// A hierarchy over spheres; see the module docs.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// The point node planes are stored relative to.
    origin: Vec3,
    nodes: Vec<Node>,
    leaves: Vec<Compact>,
    /// The root: a node index, or a leaf reference.
    root: u32,
    depth: usize,
    spheres: usize,
}

/// What a hierarchy holds and what it costs in memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BvhStats {
    /// Spheres in the hierarchy (the compact ones that can be hit).
    pub spheres: usize,
    /// Wide nodes.
    pub nodes: usize,
    /// Leaf blocks.
    pub leaves: usize,
    /// Wide nodes on the longest path from the root to a leaf (a lone leaf is depth 1).
    pub depth: usize,
    /// Bytes of the nodes.
    pub node_bytes: usize,
    /// Bytes of the leaf blocks (which hold the spheres' own data, 20 bytes each, too).
    pub leaf_bytes: usize,
}

impl Bvh {
    /// A hierarchy over `spheres` (id, centre, r² exactly as the flat blocks hold them);
    /// `None` if none of them can be hit.
    pub(crate) fn build(spheres: &[(i32, Vec3, f32)]) -> Option<Bvh> {
        let origin = build::centre_of(spheres);
        let items: Vec<Item> = spheres
            .iter()
            .filter_map(|&(id, c, r2)| Item::new(id, c, r2, origin))
            .collect();
        if items.is_empty() {
            return None;
        }
        let spheres = items.len();
        let built = build::build(items);
        Some(Bvh {
            origin,
            nodes: built.nodes,
            leaves: built.leaves,
            root: built.root,
            depth: built.depth,
            spheres,
        })
    }

    pub fn stats(&self) -> BvhStats {
        BvhStats {
            spheres: self.spheres,
            nodes: self.nodes.len(),
            leaves: self.leaves.len(),
            depth: self.depth,
            node_bytes: std::mem::size_of_val(self.nodes.as_slice()),
            leaf_bytes: std::mem::size_of_val(self.leaves.as_slice()),
        }
    }
}
