//! Contributions on their way to the tile: added to their sample, or splatted onto a
//! pixel, once their shadow ray is known to be unblocked; with per-strategy images, each
//! kept with its strategy too.

use glam::Vec3;
use neumann_kernels::wide::{f32x8, i32x8};
use neumann_kernels::{LANES, RayBatch};

use super::Ctx;
use super::connect::Contribution;
use crate::camera::Raster;
use crate::integrator::wave::{Packets, packed_struct};
use crate::integrator::{Splat, StrategyRecord, TileSamples};
use crate::lanes::{I, Int, Lanes, Mask, Real, V, W8};
use crate::sampler::Filter;

/// Where one tile's contributions go.
pub(super) struct Sink<'a> {
    pub out: &'a mut TileSamples,
    pub record: bool,
    /// The filter splats spread by, over an image of this size.
    pub filter: Filter,
    pub size: (u32, u32),
    /// Whether the filter is the default box of one pixel, whose splat is one pixel's.
    pixel_box: bool,
    /// Splats with the sample that made them, in the order they were made (sorted by
    /// sample before they reach the tile, so that every pixel's splats come in sample
    /// order, as the reference makes them).
    pub splats: &'a mut Vec<(u32, Splat)>,
}

impl<'a> Sink<'a> {
    /// A tile's sink: its samples, the splats' buffer, and the filter and image size of
    /// `ctx`.
    pub fn new(ctx: &Ctx, out: &'a mut TileSamples, splats: &'a mut Vec<(u32, Splat)>) -> Self {
        let cam = ctx.scene.camera();
        Sink {
            out,
            record: ctx.cfg.record_strategies,
            filter: ctx.filter,
            size: (cam.width, cam.height),
            pixel_box: ctx.filter.is_pixel_box(),
            splats,
        }
    }

    /// `value` (weighted by `weight`) of strategy `strategy` to sample `slot`.
    #[inline(always)]
    pub fn sample(&mut self, slot: u32, value: Vec3, weight: f32, strategy: u32) {
        self.out.values[slot as usize] += value;
        if self.record {
            self.keep(strategy, slot, false, value, unweighted(value, weight));
        }
    }

    /// `value` of strategy `strategy`, made by sample `slot`, onto the pixels whose filter
    /// covers image position `raster`'s lane `l`, each weighted by the filter there.
    #[inline(always)]
    pub fn splat<L: Lanes>(
        &mut self,
        slot: u32,
        (raster, l): (&Raster<L>, usize),
        value: Vec3,
        weight: f32,
        strategy: u32,
    ) {
        let (filter, size) = (self.filter, self.size);
        if self.pixel_box {
            // The box's footprint is the one pixel, at weight 1: read it without the loop.
            let pixel = raster.iy.lane(l) as u32 * size.0 + raster.ix.lane(l) as u32;
            self.splats.push((slot, Splat { pixel, value }));
            if self.record {
                self.keep(strategy, pixel, true, value, unweighted(value, weight));
            }
            return;
        }
        let at = RasterPoint::lane(raster, l);
        filter.footprint((at.ix, at.iy), (at.fx, at.fy), size, |pixel, w| {
            let value = if w == 1.0 { value } else { value * w };
            self.splats.push((slot, Splat { pixel, value }));
            if self.record {
                self.keep(strategy, pixel, true, value, unweighted(value, weight));
            }
        });
    }

    /// A contribution kept for the per-strategy images.
    #[inline(always)]
    pub fn keep(
        &mut self,
        strategy: u32,
        target: u32,
        splat: bool,
        weighted: Vec3,
        unweighted: Vec3,
    ) {
        if self.record {
            self.out.records.push(StrategyRecord {
                strategy,
                target,
                splat,
                weighted,
                unweighted,
            });
        }
    }

    /// Moves the splats to the tile, sample by sample, each sample's in the order made.
    pub fn finish(&mut self, slots: usize) {
        let mut starts = vec![0u32; slots + 1];
        for (slot, _) in self.splats.iter() {
            starts[*slot as usize + 1] += 1;
        }
        for i in 0..slots {
            starts[i + 1] += starts[i];
        }
        let out = &mut self.out.splats;
        out.clear();
        out.resize(
            self.splats.len(),
            Splat {
                pixel: 0,
                value: Vec3::ZERO,
            },
        );
        for (slot, s) in self.splats.drain(..) {
            let k = &mut starts[slot as usize];
            out[*k as usize] = s;
            *k += 1;
        }
    }
}

/// One lane of a [`Raster`].
#[derive(Clone, Copy, Debug)]
struct RasterPoint {
    pub ix: i32,
    pub iy: i32,
    pub fx: f32,
    pub fy: f32,
}

impl RasterPoint {
    #[inline(always)]
    pub fn lane<L: Lanes>(r: &Raster<L>, l: usize) -> RasterPoint {
        RasterPoint {
            ix: r.ix.lane(l),
            iy: r.iy.lane(l),
            fx: r.fx.lane(l),
            fy: r.fy.lane(l),
        }
    }
}

/// The unweighted contribution of a weighted one.
#[inline(always)]
fn unweighted(value: Vec3, weight: f32) -> Vec3 {
    if weight > 0.0 {
        value / weight
    } else {
        Vec3::ZERO
    }
}

/// Lane `l` of a vector.
#[inline(always)]
pub(super) fn vec3<L: Lanes>(v: V<L>, l: usize) -> Vec3 {
    Vec3::from_array(v.lane(l))
}

/// A packet of contributions waiting for their shadow rays.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Pending {
    /// The sample that made each, and where a splat lands.
    slot: i32x8,
    raster: Raster<W8>,
    value: V<W8>,
    weight: f32x8,
    strategy: i32x8,
}

packed_struct!(Raster<W8> { ix, iy, fx, fy });

packed_struct!(Pending {
    slot,
    raster,
    value,
    weight,
    strategy
});

/// A wave's shadow rays and the contributions they carry, one per ray, in order.
#[derive(Default)]
pub(super) struct Queue {
    pub shadow: RayBatch,
    pending: Packets<Pending>,
    blocked: Vec<u8>,
}

impl Queue {
    pub fn clear(&mut self) {
        self.shadow.clear();
        self.pending.clear();
    }

    /// Queues the lanes of `c` that carry anything, made by samples `slot` for strategies
    /// `strategy`.
    #[inline(always)]
    pub fn push(&mut self, c: &Contribution<W8>, slot: I<W8>, strategy: I<W8>) {
        let keep = c.ok.bitmask();
        self.shadow.push_lanes(&c.ray.packet(), keep);
        let p = Pending {
            slot,
            raster: c.raster,
            value: c.value,
            weight: c.weight,
            strategy,
        };
        self.pending.push_lanes(&p, keep);
    }

    /// Traces the shadow rays and hands the unblocked contributions to `sink`, in order:
    /// as splats, or to their samples.
    pub fn resolve(&mut self, tracer: &dyn crate::tracer::Tracer, sink: &mut Sink, splats: bool) {
        if self.shadow.is_empty() {
            return;
        }
        sink.out.rays.add_shadow_batch(self.shadow.len());
        self.blocked.clear();
        self.blocked.resize(self.shadow.num_packets(), 0);
        tracer.occluded(&self.shadow, &mut self.blocked);
        let n = self.pending.len();
        for (k, (p, &blocked)) in self.pending.packets().iter().zip(&self.blocked).enumerate() {
            let lanes = (n - k * LANES).min(LANES);
            let mut open = !(blocked as u32) & ((1 << lanes) - 1);
            while open != 0 {
                let l = open.trailing_zeros() as usize;
                open &= open - 1;
                let (slot, value) = (p.slot.lane(l) as u32, vec3::<W8>(p.value, l));
                let (weight, strategy) = (p.weight.lane(l), p.strategy.lane(l) as u32);
                if splats {
                    sink.splat(slot, (&p.raster, l), value, weight, strategy);
                } else {
                    sink.sample(slot, value, weight, strategy);
                }
            }
        }
    }
}
