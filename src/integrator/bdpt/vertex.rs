//! A subpath vertex as the connections read it, of either subpath, and its stored form:
//! one fixed-size record per vertex, written and read eight at a time by transposing
//! blocks of eight records rather than lane by lane (the records are 32-byte aligned, so
//! no block of one straddles a cache line).

use neumann_kernels::LANES;
use neumann_kernels::wide::{bytemuck, f32x8, f64x4, i32x8};

use crate::integrator::mis::SubpathMis;
use crate::lanes::{F, F64x8, I, Lanes, Row, V, V3, W8};

/// A vertex that connections can end at: a non-delta surface point of a light or a camera
/// subpath.
#[derive(Clone, Copy, Debug, Default)]
pub struct SubpathVertex<L: Lanes> {
    pub slot: I<L>,
    pub x: V<L>,
    pub n: V<L>,
    pub err: F<L>,
    /// Toward the previous vertex of its subpath.
    pub to_prev: V<L>,
    /// Throughput up to this vertex (its own BSDF not included).
    pub beta: V<L>,
    pub material: I<L>,
    pub mis: SubpathMis<L>,
    /// Segments from the subpath's start (the point on the light, or the eye).
    pub depth: I<L>,
}

/// One vertex: `words` (two rows, word `k` in row `k / 8`) holds `x`, `n`, `to_prev`,
/// `beta` (three each), `err`, then the bits of `slot`, `material` and `depth`; `mis`
/// holds `dvcm` and `dvc` (and two unused).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct VertexRecord {
    words: [Row; 2],
    mis: [f64; 4],
}

const X: usize = 0;
const N: usize = 3;
const TO_PREV: usize = 6;
const BETA: usize = 9;
const ERR: usize = 12;
const SLOT: usize = 13;
const MATERIAL: usize = 14;
const DEPTH: usize = 15;

impl VertexRecord {
    fn word(&self, k: usize) -> f32 {
        self.words[k / 8].0[k % 8]
    }

    pub fn slot(&self) -> usize {
        self.word(SLOT).to_bits() as usize
    }

    pub fn depth(&self) -> i32 {
        self.word(DEPTH).to_bits() as i32
    }
}

/// The records of the eight lanes of `v`.
#[inline(always)]
fn records(v: &SubpathVertex<W8>) -> [VertexRecord; LANES] {
    let bits = |x: i32x8| -> f32x8 { bytemuck::cast(x) };
    let mut w = [f32x8::ZERO; 16];
    for (at, p) in [(X, v.x), (N, v.n), (TO_PREV, v.to_prev), (BETA, v.beta)] {
        w[at..at + 3].copy_from_slice(&[p.x, p.y, p.z]);
    }
    w[ERR] = v.err;
    w[SLOT] = bits(v.slot);
    w[MATERIAL] = bits(v.material);
    w[DEPTH] = bits(v.depth);
    let blocks = [0, 1].map(|b| f32x8::transpose(std::array::from_fn(|k| w[8 * b + k])));
    let (dvcm, dvc) = (v.mis.dvcm.halves(), v.mis.dvc.halves());
    let mis = [0, 1].map(|h| f64x4::transpose([dvcm[h], dvc[h], f64x4::ZERO, f64x4::ZERO]));
    std::array::from_fn(|l| VertexRecord {
        words: blocks.map(|b| Row(b[l].to_array())),
        mis: mis[l / 4][l % 4].to_array(),
    })
}

/// Appends the lanes of `v` set in `bits` to `out`, in lane order.
#[inline(always)]
pub(super) fn push_lanes(out: &mut Vec<VertexRecord>, v: &SubpathVertex<W8>, bits: u32) {
    if bits == 0 {
        return;
    }
    let rows = records(v);
    let mut bits = bits;
    while bits != 0 {
        let l = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        out.push(rows[l]);
    }
}

/// The records of eight vertices as lanes.
#[inline(always)]
pub(super) fn gather(rows: [&VertexRecord; LANES]) -> SubpathVertex<W8> {
    let [a, b] = [0, 1].map(|r| W8::rows(|l| &rows[l].words[r]));
    let w: [f32x8; 16] = std::array::from_fn(|k| if k < 8 { a[k] } else { b[k - 8] });
    let half =
        |h: usize| f64x4::transpose(std::array::from_fn(|l| f64x4::new(rows[4 * h + l].mis)));
    let (lo, hi) = (half(0), half(1));
    let v3 = |at: usize| V3::new(w[at], w[at + 1], w[at + 2]);
    let int = |at: usize| -> i32x8 { bytemuck::cast(w[at]) };
    SubpathVertex {
        slot: int(SLOT),
        x: v3(X),
        n: v3(N),
        err: w[ERR],
        to_prev: v3(TO_PREV),
        beta: v3(BETA),
        material: int(MATERIAL),
        mis: SubpathMis {
            dvcm: F64x8::from_halves(lo[0], hi[0]),
            dvc: F64x8::from_halves(lo[1], hi[1]),
        },
        depth: int(DEPTH),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{D, Int, Real};

    /// Vertices stored from lanes and gathered back, in any order, hold every field of
    /// every lane, bit for bit (the negative zero, the huge f64 and the -1 material
    /// included), and only the lanes asked for are stored.
    #[test]
    fn eight_lane_vertices_come_back_as_stored() {
        let f = |k: f32| F::<W8>::from_fn(|l| k * (l as f32 + 0.5) - 3.0);
        let v = SubpathVertex::<W8> {
            slot: I::<W8>::from_fn(|l| 7 - l as i32),
            x: V3::new(f(1.0), f(-2.0), F::<W8>::splat(-0.0)),
            n: V3::new(f(0.25), f(0.5), f(0.75)),
            err: f(1e-6),
            to_prev: V3::new(f(3.0), f(5.0), f(7.0)),
            beta: V3::new(f(0.1), f(0.2), f(0.3)),
            material: I::<W8>::from_fn(|l| l as i32 - 1),
            mis: SubpathMis {
                dvcm: D::<W8>::from_fn(|l| 1e300 * (l as f64 + 1.0)),
                dvc: D::<W8>::from_fn(|l| -(l as f64) / 3.0),
            },
            depth: I::<W8>::from_fn(|l| 1 + l as i32 % 3),
        };
        let mut stored = Vec::new();
        push_lanes(&mut stored, &v, 0b1011_0110);
        assert_eq!(
            stored.iter().map(|r| r.slot()).collect::<Vec<_>>(),
            [6, 5, 3, 2, 0]
        );
        push_lanes(&mut stored, &v, 0b0100_1001);
        assert_eq!(stored.len(), LANES);
        // Lane l of the gathered vertex reads the record of lane `order[l]`.
        let order = [7usize, 0, 3, 3, 6, 1, 2, 5];
        let row = |l: usize| stored.iter().find(|r| r.slot() == 7 - l).unwrap();
        let got = gather(std::array::from_fn(|l| row(order[l])));
        let bits = |a: F<W8>, l: usize| a.lane(l).to_bits();
        let bits3 = |a: V<W8>, l: usize| [bits(a.x, l), bits(a.y, l), bits(a.z, l)];
        for (l, &k) in order.iter().enumerate() {
            assert_eq!(got.slot.lane(l), v.slot.lane(k));
            for (a, b) in [
                (got.x, v.x),
                (got.n, v.n),
                (got.to_prev, v.to_prev),
                (got.beta, v.beta),
            ] {
                assert_eq!(bits3(a, l), bits3(b, k), "lane {l}");
            }
            assert_eq!(bits(got.err, l), bits(v.err, k));
            assert_eq!(got.material.lane(l), v.material.lane(k));
            assert_eq!(got.depth.lane(l), v.depth.lane(k));
            assert_eq!(got.mis.dvcm.lane(l).to_bits(), v.mis.dvcm.lane(k).to_bits());
            assert_eq!(got.mis.dvc.lane(l).to_bits(), v.mis.dvc.lane(k).to_bits());
        }
    }
}
