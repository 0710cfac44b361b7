//! The light vertices a tile's joins read: one fixed-size record per vertex, grouped by
//! sample, and gathered eight at a time by transposing blocks of eight records rather than
//! lane by lane (the records are 32-byte aligned, so no block of one straddles a cache
//! line).

use neumann_kernels::LANES;
use neumann_kernels::wide::{bytemuck, f32x8, f64x4, i32x8};

use super::light_subpath::LightVertex;
use crate::integrator::mis::SubpathMis;
use crate::lanes::{F64x8, I, Int, M, Mask, Real, V3, W8};

/// One light vertex: `words` holds `x`, `n`, `wi`, `beta` (three each), `err`, then the
/// bits of `slot`, `material` and `depth`; `mis` holds `dvcm` and `dvc` (and two unused).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct LightRecord {
    words: [f32; 16],
    mis: [f64; 4],
}

const X: usize = 0;
const N: usize = 3;
const WI: usize = 6;
const BETA: usize = 9;
const ERR: usize = 12;
const SLOT: usize = 13;
const MATERIAL: usize = 14;
const DEPTH: usize = 15;

impl LightRecord {
    /// Lane `l` of `v`.
    #[inline(always)]
    pub fn of(v: &LightVertex<W8>, l: usize) -> LightRecord {
        let mut w = [0.0f32; 16];
        for (at, p) in [(X, v.x), (N, v.n), (WI, v.wi), (BETA, v.beta)] {
            w[at..at + 3].copy_from_slice(&p.lane(l));
        }
        w[ERR] = v.err.lane(l);
        let bits = |x: i32| f32::from_bits(x as u32);
        w[SLOT] = bits(v.slot.lane(l));
        w[MATERIAL] = bits(v.material.lane(l));
        w[DEPTH] = bits(v.depth.lane(l));
        LightRecord {
            words: w,
            mis: [v.mis.dvcm.lane(l), v.mis.dvc.lane(l), 0.0, 0.0],
        }
    }

    fn slot(&self) -> usize {
        self.words[SLOT].to_bits() as usize
    }

    fn depth(&self) -> i32 {
        self.words[DEPTH].to_bits() as i32
    }
}

/// The records of eight vertices as lanes.
#[inline(always)]
fn gather(rows: [&LightRecord; LANES]) -> LightVertex<W8> {
    let mut w = [f32x8::ZERO; 16];
    for b in 0..2 {
        let block: [f32x8; 8] =
            std::array::from_fn(|l| f32x8::new(std::array::from_fn(|k| rows[l].words[8 * b + k])));
        w[8 * b..8 * b + 8].copy_from_slice(&f32x8::transpose(block));
    }
    let half =
        |h: usize| f64x4::transpose(std::array::from_fn(|l| f64x4::new(rows[4 * h + l].mis)));
    let (lo, hi) = (half(0), half(1));
    let v3 = |at: usize| V3::new(w[at], w[at + 1], w[at + 2]);
    let int = |at: usize| -> i32x8 { bytemuck::cast(w[at]) };
    LightVertex {
        slot: int(SLOT),
        x: v3(X),
        n: v3(N),
        err: w[ERR],
        wi: v3(WI),
        beta: v3(BETA),
        material: int(MATERIAL),
        mis: SubpathMis {
            dvcm: F64x8::from_halves(lo[0], hi[0]),
            dvc: F64x8::from_halves(lo[1], hi[1]),
        },
        depth: int(DEPTH),
    }
}

/// A tile's light vertices: as stored (wave by wave), then grouped by sample.
#[derive(Default)]
pub(super) struct LightStore {
    stored: Vec<LightRecord>,
    vertices: Vec<LightRecord>,
    /// Sample `s`'s vertices are `vertices[starts[s] .. starts[s + 1]]`.
    starts: Vec<u32>,
    at: Vec<u32>,
}

impl LightStore {
    pub fn clear(&mut self) {
        self.stored.clear();
    }

    /// Stores lane `l` of `v`.
    #[inline(always)]
    pub fn push(&mut self, v: &LightVertex<W8>, l: usize) {
        self.stored.push(LightRecord::of(v, l));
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
            .resize(self.stored.len(), LightRecord::default());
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
    vertices: &'a [LightRecord],
    starts: &'a [u32],
}

impl Grouped<'_> {
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// How many of each lane's sample's light vertices a camera vertex of depth `depth`
    /// can join: those that keep the path within `max_depth` segments.
    #[inline(always)]
    pub fn usable(&self, slots: I<W8>, depth: I<W8>, max_depth: u32, m: M<W8>) -> [u32; LANES] {
        std::array::from_fn(|l| {
            if !m.is_set(l) {
                return 0;
            }
            let slot = slots.lane(l) as usize;
            let (a, b) = (self.starts[slot] as usize, self.starts[slot + 1] as usize);
            let room = max_depth as i32 - depth.lane(l) - 1;
            let run = &self.vertices[a..b];
            // Usually the deepest fits, and then all do.
            match run.last() {
                Some(y) if y.depth() > room => {
                    run.iter().position(|y| y.depth() > room).unwrap_or(0) as u32
                }
                _ => run.len() as u32,
            }
        })
    }

    /// Light vertex `k` of each lane's sample (lanes not in `has` take the first vertex).
    #[inline(always)]
    pub fn fetch(&self, slots: I<W8>, k: u32, has: u32) -> LightVertex<W8> {
        gather(std::array::from_fn(|l| {
            let i = if has & (1 << l) != 0 {
                self.starts[slots.lane(l) as usize] as usize + k as usize
            } else {
                0
            };
            &self.vertices[i]
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{D, F};

    /// A vertex stored lane by lane and fetched back holds every field of every lane, bit
    /// for bit (the negative zero, the huge f64 and the -1 material included).
    #[test]
    fn eight_lane_light_vertices_come_back_as_stored() {
        let f = |k: f32| F::<W8>::from_fn(|l| k * (l as f32 + 0.5) - 3.0);
        let v = LightVertex::<W8> {
            slot: I::<W8>::from_fn(|l| 7 - l as i32),
            x: V3::new(f(1.0), f(-2.0), F::<W8>::splat(-0.0)),
            n: V3::new(f(0.25), f(0.5), f(0.75)),
            err: f(1e-6),
            wi: V3::new(f(3.0), f(5.0), f(7.0)),
            beta: V3::new(f(0.1), f(0.2), f(0.3)),
            material: I::<W8>::from_fn(|l| l as i32 - 1),
            mis: SubpathMis {
                dvcm: D::<W8>::from_fn(|l| 1e300 * (l as f64 + 1.0)),
                dvc: D::<W8>::from_fn(|l| -(l as f64) / 3.0),
            },
            depth: I::<W8>::from_fn(|l| 1 + l as i32 % 3),
        };
        let mut store = LightStore::default();
        for l in 0..LANES {
            store.push(&v, l);
        }
        let grouped = store.group(LANES);
        let got = grouped.fetch(v.slot, 0, 0xff);
        let bits = |a: F<W8>| a.to_array().map(f32::to_bits);
        let bits3 = |a: crate::lanes::V<W8>| [bits(a.x), bits(a.y), bits(a.z)];
        let bits64 = |a: D<W8>| std::array::from_fn::<u64, 8, _>(|l| a.lane(l).to_bits());
        assert_eq!(got.slot.to_array(), v.slot.to_array());
        for (a, b) in [
            (got.x, v.x),
            (got.n, v.n),
            (got.wi, v.wi),
            (got.beta, v.beta),
        ] {
            assert_eq!(bits3(a), bits3(b));
        }
        assert_eq!(bits(got.err), bits(v.err));
        assert_eq!(got.material.to_array(), v.material.to_array());
        assert_eq!(got.depth.to_array(), v.depth.to_array());
        assert_eq!(bits64(got.mis.dvcm), bits64(v.mis.dvcm));
        assert_eq!(bits64(got.mis.dvc), bits64(v.mis.dvc));
    }
}
