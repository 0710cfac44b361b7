//! The backend seam: integrators hand a tracer a batch of rays and get back hits or
//! occlusion bits. `ScalarTracer` is the reference; `PacketTracer` walks the batch eight
//! rays at a time; `WideTracer` tests one ray against eight primitives at a time. All three
//! return bit-identical answers (see `neumann-kernels`).

use neumann_kernels::{Geometry, Hit, LANES, Ray, RayBatch};

/// Something that answers closest-hit and any-hit queries for batches of rays.
pub trait Tracer: Sync {
    /// `hits[i]` = closest hit of ray `i` in its `(tmin, tmax)`.
    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit]);
    /// `blocked[i]` = whether anything is hit by ray `i` in its `(tmin, tmax)`.
    fn occluded(&self, rays: &RayBatch, blocked: &mut [bool]);
    /// Whether integrators should also shade in eight SIMD lanes where they can (light
    /// sampling), bit-identical to shading one at a time: the packet backend's choice.
    fn shade_in_lanes(&self) -> bool {
        false
    }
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
}

pub struct ScalarTracer<'a>(pub &'a Geometry);
pub struct PacketTracer<'a>(pub &'a Geometry);
pub struct WideTracer<'a>(pub &'a Geometry);

fn check(rays: &RayBatch, n: usize) {
    assert!(
        n >= rays.len(),
        "output holds {n} entries for {} rays",
        rays.len()
    );
}

/// The one-ray-at-a-time backends: `f` answers ray `i` into `out[i]`.
#[inline]
fn each_ray<T>(rays: &RayBatch, out: &mut [T], f: impl Fn(&Ray) -> T) {
    check(rays, out.len());
    for (i, o) in out.iter_mut().take(rays.len()).enumerate() {
        *o = f(&rays.get(i));
    }
}

impl Tracer for ScalarTracer<'_> {
    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit]) {
        each_ray(rays, hits, |r| self.0.intersect(r));
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [bool]) {
        each_ray(rays, blocked, |r| self.0.occluded(r));
    }
}

impl Tracer for PacketTracer<'_> {
    fn shade_in_lanes(&self) -> bool {
        true
    }

    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit]) {
        check(rays, hits.len());
        let hits = &mut hits[..rays.len()];
        for (p, out) in rays.packets().iter().zip(hits.chunks_mut(LANES)) {
            let h = self.0.intersect8(p);
            let (t, prim) = (h.t.to_array(), h.prim.to_array());
            for (l, o) in out.iter_mut().enumerate() {
                *o = Hit {
                    t: t[l],
                    prim: prim[l] as u32, // -1 is NO_HIT (u32::MAX)
                };
            }
        }
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [bool]) {
        check(rays, blocked.len());
        let blocked = &mut blocked[..rays.len()];
        for (p, out) in rays.packets().iter().zip(blocked.chunks_mut(LANES)) {
            let bits = self.0.occluded8(p).to_bitmask();
            for (l, o) in out.iter_mut().enumerate() {
                *o = bits & (1 << l) != 0;
            }
        }
    }
}

impl Tracer for WideTracer<'_> {
    fn intersect(&self, rays: &RayBatch, hits: &mut [Hit]) {
        each_ray(rays, hits, |r| self.0.intersect_wide(r));
    }

    fn occluded(&self, rays: &RayBatch, blocked: &mut [bool]) {
        each_ray(rays, blocked, |r| self.0.occluded_wide(r));
    }
}
