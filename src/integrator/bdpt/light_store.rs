//! The light vertices a tile's joins read: stored wave by wave as [`VertexRecord`]s, then
//! grouped by sample.

use super::vertex::{SubpathVertex, VertexRecord, push_lanes};
use crate::lanes::W8;

/// A tile's light vertices: as stored (wave by wave), then grouped by sample.
#[derive(Default)]
pub(super) struct LightStore {
    stored: Vec<VertexRecord>,
    vertices: Vec<VertexRecord>,
    /// Sample `s`'s vertices are `vertices[starts[s] .. starts[s + 1]]`.
    starts: Vec<u32>,
    at: Vec<u32>,
}

impl LightStore {
    pub fn clear(&mut self) {
        self.stored.clear();
    }

    /// Stores the lanes of `v` set in `bits`.
    #[inline(always)]
    pub fn push_lanes(&mut self, v: &SubpathVertex<W8>, bits: u32) {
        push_lanes(&mut self.stored, v, bits);
    }

    /// Groups the vertices stored by sample, for `slots` samples (a stable counting sort:
    /// each sample's stay in depth order, as they were stored wave by wave).
    pub fn group(&mut self, slots: usize) -> Grouped<'_> {
        let starts = &mut self.starts;
        starts.clear();
        starts.resize(slots + 1, 0);
        for v in &self.stored {
            starts[v.slot() + 1] += 1;
        }
        for i in 0..slots {
            starts[i + 1] += starts[i];
        }
        self.vertices.clear();
        self.vertices
            .resize(self.stored.len(), VertexRecord::default());
        self.at.clear();
        self.at.extend_from_slice(&starts[..slots]);
        for v in &self.stored {
            let k = &mut self.at[v.slot()];
            self.vertices[*k as usize] = *v;
            *k += 1;
        }
        Grouped {
            vertices: &self.vertices,
            starts: &self.starts,
        }
    }
}

/// Each sample's light vertices, in depth order.
#[derive(Clone, Copy)]
pub(super) struct Grouped<'a> {
    vertices: &'a [VertexRecord],
    starts: &'a [u32],
}

impl<'a> Grouped<'a> {
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// The light vertices of sample `slot` that a camera vertex of depth `depth` can join:
    /// those that keep the path within `max_depth` segments.
    #[inline(always)]
    pub fn usable(&self, slot: usize, depth: i32, max_depth: u32) -> &'a [VertexRecord] {
        let (a, b) = (self.starts[slot] as usize, self.starts[slot + 1] as usize);
        let room = max_depth as i32 - depth - 1;
        let run = &self.vertices[a..b];
        // Usually the deepest fits, and then all do.
        match run.last() {
            Some(y) if y.depth() > room => {
                &run[..run.iter().position(|y| y.depth() > room).unwrap_or(0)]
            }
            _ => run,
        }
    }
}
