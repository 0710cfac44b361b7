//! The backend seam: integrators ask a tracer for the closest hit or the occlusion of one
//! ray (the reference integrators) or of a batch of rays, packet by packet (the wavefront
//! integrators). `ScalarTracer` is the reference; `PacketTracer` walks a batch eight rays
//! at a time; `WideTracer` tests one ray against eight primitives at a time. All three
//! return bit-identical answers (see `neumann-kernels`).

use neumann_kernels::wide::{f32x8, i32x8};
use neumann_kernels::{Geometry, Hit, Hit8, LANES, Ray, RayBatch};

/// Something that answers closest-hit and any-hit queries.
pub trait Tracer: Sync {
    /// The closest hit of `ray` in its `(tmin, tmax)`.
    fn intersect_one(&self, ray: &Ray) -> Hit;
    /// Whether anything is hit by `ray` in its `(tmin, tmax)`.
    fn occluded_one(&self, ray: &Ray) -> bool;
    /// `hits[k]` = the closest hits of packet `k` of `rays` (`prim` -1 for no hit).
    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit8]);
    /// Bit `l` of `blocked[k]` = whether ray `l` of packet `k` is blocked.
    fn occluded(&self, rays: &RayBatch, blocked: &mut [u8]);
}

/// Which tracer to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// One ray at a time (the reference).
    Scalar,
    /// Eight rays per SIMD packet.
    Packet,
    /// One ray against eight primitives per SIMD step.
    Wide,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Scalar => "scalar",
            Backend::Packet => "packet",
            Backend::Wide => "wide",
        }
    }

    /// A tracer of this kind over `geo`.
    pub fn tracer(self, geo: &Geometry) -> Box<dyn Tracer + '_> {
        match self {
            Backend::Scalar => Box::new(ScalarTracer(geo)),
            Backend::Packet => Box::new(PacketTracer(geo)),
            Backend::Wide => Box::new(WideTracer(geo)),
        }
    }

    /// Whether renders on this backend run the wavefront integrators (eight paths at a
    /// time) rather than the reference integrators (one path at a time).
    pub fn wavefront(self) -> bool {
        self == Backend::Packet
    }
}

pub struct ScalarTracer<'a>(pub &'a Geometry);
pub struct PacketTracer<'a>(pub &'a Geometry);
pub struct WideTracer<'a>(pub &'a Geometry);

fn check(rays: &RayBatch, n: usize) {
    assert!(
        n >= rays.num_packets(),
        "output holds {n} packets for {} rays",
        rays.len()
    );
}

/// A batch answered one ray at a time by `f`, packed into packets.
#[inline]
fn hits_one_by_one(rays: &RayBatch, hits: &mut [Hit8], f: impl Fn(&Ray) -> Hit) {
    check(rays, hits.len());
    for (k, out) in hits.iter_mut().take(rays.num_packets()).enumerate() {
        let n = (rays.len() - k * LANES).min(LANES);
        let (mut t, mut prim) = ([f32::NAN; LANES], [-1i32; LANES]);
        for l in 0..n {
            let h = f(&rays.get(k * LANES + l));
            t[l] = h.t;
            prim[l] = if h.is_hit() { h.prim as i32 } else { -1 };
        }
        *out = Hit8 {
            t: f32x8::new(t),
            prim: i32x8::new(prim),
        };
    }
}

/// Occlusion of a batch answered one ray at a time by `f`.
#[inline]
fn blocked_one_by_one(rays: &RayBatch, blocked: &mut [u8], f: impl Fn(&Ray) -> bool) {
    check(rays, blocked.len());
    for (k, out) in blocked.iter_mut().take(rays.num_packets()).enumerate() {
        let n = (rays.len() - k * LANES).min(LANES);
        *out = (0..n).fold(0, |bits, l| bits | (f(&rays.get(k * LANES + l)) as u8) << l);
    }
}

impl Tracer for ScalarTracer<'_> {
    #[inline]
    fn intersect_one(&self, ray: &Ray) -> Hit {
        self.0.intersect(ray)
    }

    #[inline]
    fn occluded_one(&self, ray: &Ray) -> bool {
        self.0.occluded(ray)
    }

    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit8]) {
        hits_one_by_one(rays, hits, |r| self.0.intersect(r));
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [u8]) {
        blocked_one_by_one(rays, blocked, |r| self.0.occluded(r));
    }
}

impl Tracer for PacketTracer<'_> {
    fn intersect_one(&self, ray: &Ray) -> Hit {
        self.0
            .intersect8(&neumann_kernels::Ray8::from_rays(&[*ray]))
            .lane(0)
    }

    fn occluded_one(&self, ray: &Ray) -> bool {
        self.0
            .occluded8(&neumann_kernels::Ray8::from_rays(&[*ray]))
            .to_bitmask()
            & 1
            != 0
    }

    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit8]) {
        check(rays, hits.len());
        for (p, out) in rays.packets().iter().zip(hits.iter_mut()) {
            *out = self.0.intersect8(p);
        }
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [u8]) {
        check(rays, blocked.len());
        for (p, out) in rays.packets().iter().zip(blocked.iter_mut()) {
            *out = self.0.occluded8(p).to_bitmask() as u8;
        }
    }
}

impl Tracer for WideTracer<'_> {
    #[inline]
    fn intersect_one(&self, ray: &Ray) -> Hit {
        self.0.intersect_wide(ray)
    }

    #[inline]
    fn occluded_one(&self, ray: &Ray) -> bool {
        self.0.occluded_wide(ray)
    }

    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit8]) {
        hits_one_by_one(rays, hits, |r| self.0.intersect_wide(r));
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [u8]) {
        blocked_one_by_one(rays, blocked, |r| self.0.occluded_wide(r));
    }
}
