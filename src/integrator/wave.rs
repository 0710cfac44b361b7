//! The wavefront integrators' storage: state that lives in packets of eight lanes from the
//! start, lists of such packets that take a packet's chosen lanes at the end (one lane
//! permute a field, [`Appender`], as [`RayBatch::push_lanes`] takes rays), so that the
//! paths that end drop out and packets stay full.

use neumann_kernels::wide::{bytemuck, f32x8, i32x8, u32x8};
use neumann_kernels::{Appender, LANES};

use crate::lanes::rng::{LaneRng, Word8};
use crate::lanes::{F64x8, V3, W8};
use crate::sampler::Draws;

/// A value of eight lanes whose chosen lanes can be appended to a list of packets.
pub trait Packed: Copy + Default {
    /// Appends the lanes `a` chose: into `cur` from the list's end, the rest into `next`.
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender);
}

impl Packed for f32x8 {
    #[inline(always)]
    fn append(&self, cur: &mut f32x8, next: &mut f32x8, a: &Appender) {
        a.append(cur, next, *self);
    }
}

/// A 32-bit lane type appended through its bits.
macro_rules! packed_bits {
    ($t:ty) => {
        impl Packed for $t {
            #[inline(always)]
            fn append(&self, cur: &mut $t, next: &mut $t, a: &Appender) {
                let (mut c, mut n): (f32x8, f32x8) = (bytemuck::cast(*cur), f32x8::ZERO);
                a.append(&mut c, &mut n, bytemuck::cast(*self));
                *cur = bytemuck::cast(c);
                *next = bytemuck::cast(n);
            }
        }
    };
}

packed_bits!(i32x8);
packed_bits!(u32x8);

impl Packed for V3<f32x8> {
    #[inline(always)]
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender) {
        self.x.append(&mut cur.x, &mut next.x, a);
        self.y.append(&mut cur.y, &mut next.y, a);
        self.z.append(&mut cur.z, &mut next.z, a);
    }
}

impl Packed for Word8 {
    #[inline(always)]
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender) {
        self.lo.append(&mut cur.lo, &mut next.lo, a);
        self.hi.append(&mut cur.hi, &mut next.hi, a);
    }
}

impl Packed for LaneRng<W8> {
    #[inline(always)]
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender) {
        for k in 0..4 {
            self.s[k].append(&mut cur.s[k], &mut next.s[k], a);
        }
    }
}

impl Packed for Draws<W8> {
    /// The lanes' streams and coordinates; the sampler's kind and strata are the render's.
    #[inline(always)]
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender) {
        self.rng.append(&mut cur.rng, &mut next.rng, a);
        // The independent sampler reads only the stream.
        if self.kind != crate::sampler::SamplerKind::Independent {
            self.key.append(&mut cur.key, &mut next.key, a);
            self.index.append(&mut cur.index, &mut next.index, a);
            self.vertex.append(&mut cur.vertex, &mut next.vertex, a);
        }
        for d in [cur, next] {
            d.kind = self.kind;
            d.strata = self.strata;
            d.forget_ahead();
        }
    }
}

impl Packed for F64x8 {
    /// An f64 lane is appended as its low and high 32-bit words.
    #[inline(always)]
    fn append(&self, cur: &mut Self, next: &mut Self, a: &Appender) {
        let split = |v: F64x8| {
            let w: [u64; LANES] = std::array::from_fn(|l| crate::lanes::Real::lane(v, l).to_bits());
            (
                u32x8::new(w.map(|x| x as u32)),
                u32x8::new(w.map(|x| (x >> 32) as u32)),
            )
        };
        let join = |lo: u32x8, hi: u32x8| {
            let (lo, hi) = (lo.to_array(), hi.to_array());
            <F64x8 as crate::lanes::Real>::from_fn(|l| {
                f64::from_bits(lo[l] as u64 | (hi[l] as u64) << 32)
            })
        };
        let (slo, shi) = split(*self);
        let (mut clo, mut chi) = split(*cur);
        let (mut nlo, mut nhi) = (u32x8::ZERO, u32x8::ZERO);
        slo.append(&mut clo, &mut nlo, a);
        shi.append(&mut chi, &mut nhi, a);
        *cur = join(clo, chi);
        *next = join(nlo, nhi);
    }
}

/// Implements [`Packed`] for a struct of packed fields.
macro_rules! packed_struct {
    ($t:ty { $($f:ident),+ $(,)? }) => {
        impl $crate::integrator::wave::Packed for $t {
            #[inline(always)]
            fn append(&self, cur: &mut Self, next: &mut Self, a: &neumann_kernels::Appender) {
                $(self.$f.append(&mut cur.$f, &mut next.$f, a);)+
            }
        }
    };
}
pub(crate) use packed_struct;

/// A list of values kept eight to a packet: element `8k + l` is lane `l` of packet `k`.
#[derive(Clone, Debug, Default)]
pub struct Packets<T> {
    len: usize,
    packets: Vec<T>,
}

impl<T: Packed> Packets<T> {
    /// Empties the list, keeping its packets for reuse: appends overwrite every lane they
    /// add, and what lanes past the end hold is never used (the ray packets beside the
    /// list leave those lanes inactive).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// The packets, the last one possibly partial.
    #[inline(always)]
    pub fn packets(&self) -> &[T] {
        &self.packets[..self.len.div_ceil(LANES)]
    }

    /// The packets, to update in place.
    #[inline(always)]
    pub fn packets_mut(&mut self) -> &mut [T] {
        let live = self.len.div_ceil(LANES);
        &mut self.packets[..live]
    }

    /// Appends the lanes of `v` set in `keep`, in lane order, straight into the packet
    /// they start in and the one after, which the list keeps beyond its last (so that a
    /// packet of state, hundreds of bytes, is never built aside and copied in).
    #[inline(always)]
    pub fn push_lanes(&mut self, v: &T, keep: u32) {
        if keep & 0xff == 0 {
            return;
        }
        let (k, a) = Appender::new(&mut self.len, keep);
        while self.packets.len() < k + 2 {
            self.packets.push(T::default());
        }
        let (head, tail) = self.packets.split_at_mut(k + 1);
        v.append(&mut head[k], &mut tail[0], &a);
    }
}
