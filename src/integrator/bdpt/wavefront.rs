//! The wavefront light tracer and BDPT: all samples of a tile advance together, eight at a
//! time. Light subpaths first, in waves, each vertex splatted to the camera as it is made;
//! their vertices grouped by sample; then camera subpaths, in waves. A wave's camera
//! vertices are stored too, and every (camera vertex, light vertex) pair of a sample is
//! joined after the wave, eight pairs at a time whatever their samples, so that packets
//! stay full though samples have different numbers of light vertices. All shadow rays of a
//! wave are one batch for the tracer, and every sample's contributions arrive in the order
//! the reference makes them.

use std::cell::RefCell;

use glam::Vec3;
use neumann_kernels::{Hit8, LANES, Ray8, RayBatch};

use super::camera_subpath::{self, CameraPath};
use super::connect::{self, strategy};
use super::light_store::{Grouped, LightStore};
use super::light_subpath::{self, LightPath};
use super::pending::{Queue, Sink, vec3};
use super::vertex::{self, VertexRecord};
use super::{BdptConfig, Ctx};
use crate::integrator::mis::SubpathMis;
use crate::integrator::wave::{Packets, packed_struct};
use crate::integrator::{Splat, TileJob, TileSamples};
use crate::lanes::{I, Int, M, Mask, V3, W8};
use crate::spawn::Rays;

packed_struct!(SubpathMis<W8> { dvcm, dvc });

packed_struct!(LightPath<W8> {
    slot,
    draws,
    beta,
    rr_scale,
    depth,
    mis,
    light,
    y0,
    cos_y0,
    emission_pdf_w
});

packed_struct!(CameraPath<W8> {
    slot,
    draws,
    beta,
    depth,
    mis,
    prev_x,
    prev_light,
    near_offset
});

/// The buffers of one tile, kept by each worker thread from tile to tile.
#[derive(Default)]
struct Scratch {
    light_paths: Packets<LightPath<W8>>,
    next_light: Packets<LightPath<W8>>,
    camera_paths: Packets<CameraPath<W8>>,
    next_camera: Packets<CameraPath<W8>>,
    rays: RayBatch,
    next_rays: RayBatch,
    hits: Vec<Hit8>,
    queue: Queue,
    lights: LightStore,
    /// A wave's joinable camera vertices.
    ends: Vec<VertexRecord>,
    splats: Vec<(u32, Splat)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Renders `job`'s samples by light tracing or BDPT into `out` (reset first). `None` if
/// the render was stopped (checked between waves).
pub fn render_tile(job: &TileJob, cfg: &BdptConfig, out: &mut TileSamples) -> Option<()> {
    let Some(ctx) = Ctx::begin_tile(job, cfg, out) else {
        return Some(());
    };
    SCRATCH.with(|sc| {
        let sc = &mut *sc.borrow_mut();
        sc.splats.clear();
        sc.lights.clear();
        let mut sink = Sink::new(&ctx, out, &mut sc.splats);
        let mut w = Waves {
            ctx,
            job,
            rays: &mut sc.rays,
            next_rays: &mut sc.next_rays,
            hits: &mut sc.hits,
            queue: &mut sc.queue,
            ends: &mut sc.ends,
        };
        if !job.scene.lights().is_empty() {
            w.light(
                &mut sc.light_paths,
                &mut sc.next_light,
                &mut sc.lights,
                &mut sink,
            )?;
        }
        if !cfg.light_only {
            let light = sc.lights.group(job.slots());
            w.camera(&mut sc.camera_paths, &mut sc.next_camera, light, &mut sink)?;
        }
        sink.finish(job.slots());
        Some(())
    })
}

/// A tile's waves: their rays, hits and shadow rays.
struct Waves<'a> {
    ctx: Ctx<'a>,
    job: &'a TileJob<'a>,
    rays: &'a mut RayBatch,
    next_rays: &'a mut RayBatch,
    hits: &'a mut Vec<Hit8>,
    queue: &'a mut Queue,
    ends: &'a mut Vec<VertexRecord>,
}

impl Waves<'_> {
    /// Intersects the wave's rays.
    fn intersect(&mut self) {
        let packets = self.rays.num_packets();
        self.hits.resize(packets, Hit8::none(&Ray8::EMPTY));
        self.job.tracer.intersect(self.rays, self.hits);
    }

    /// Every sample's light subpath: its start (strategy (1, 1)), then its vertices wave by
    /// wave, each splatted to the camera (strategies (s, 1)) and stored for the joins.
    fn light(
        &mut self,
        paths: &mut Packets<LightPath<W8>>,
        next: &mut Packets<LightPath<W8>>,
        stored: &mut LightStore,
        sink: &mut Sink,
    ) -> Option<()> {
        let ctx = self.ctx;
        paths.clear();
        self.rays.clear();
        self.queue.clear();
        for (valid, at) in self.job.sample_packets() {
            let (start, path, ray) =
                light_subpath::start::<W8>(ctx, &self.job.sampling.sampler, at);
            let c = connect::light_point::<W8>(ctx, &start);
            let c = connect::Contribution {
                ok: c.ok & <M<W8> as Mask>::from_bitmask(valid),
                ..c
            };
            let s11 = I::<W8>::splat(crate::integrator::strategy_index(1, 1) as i32);
            self.queue.push(&c, start.slot, s11);
            if ctx.cfg.max_depth >= 2 {
                let keep = start.ok.bitmask() & valid;
                paths.push_lanes(&path, keep);
                self.rays.push_lanes(&ray.packet(), keep);
            }
        }
        sink.out.rays.light += self.rays.len() as u64;
        self.queue.resolve(self.job.tracer, sink, true);
        while !self.rays.is_empty() {
            if self.job.stopped() {
                return None;
            }
            self.intersect();
            self.next_rays.clear();
            next.clear();
            self.queue.clear();
            for k in 0..self.rays.num_packets() {
                let packet = &self.rays.packets()[k];
                let p = &mut paths.packets_mut()[k];
                let hit = self.hits[k];
                let step = light_subpath::step::<W8>(
                    ctx,
                    p,
                    &Rays::of(packet),
                    (hit.prim, hit.t),
                    packet.active,
                );
                let v = &step.vertex;
                if !ctx.cfg.light_only {
                    stored.push_lanes(v, step.stored.bitmask());
                }
                if step.stored.any() {
                    let c = connect::to_camera::<W8>(ctx, v, step.stored);
                    self.queue.push(
                        &c,
                        v.slot,
                        strategy::<W8>(v.depth + I::<W8>::splat(1), I::<W8>::splat(1)),
                    );
                }
                let alive = step.alive.bitmask();
                self.next_rays.push_lanes(&step.next.packet(), alive);
                next.push_lanes(p, alive);
            }
            self.queue.resolve(self.job.tracer, sink, true);
            std::mem::swap(paths, next);
            std::mem::swap(self.rays, self.next_rays);
            sink.out.rays.light += self.rays.len() as u64;
        }
        Some(())
    }

    /// Every sample's camera subpath, wave by wave: emitter hits and the background
    /// (strategies (0, t)) as each vertex is made; next-event estimates (1, t) then, and
    /// the joins (s, t) once all the wave's vertices are made, both queued for the wave's
    /// shadow rays.
    fn camera(
        &mut self,
        paths: &mut Packets<CameraPath<W8>>,
        next: &mut Packets<CameraPath<W8>>,
        light: Grouped,
        sink: &mut Sink,
    ) -> Option<()> {
        let ctx = self.ctx;
        paths.clear();
        self.rays.clear();
        for (keep, at) in self.job.sample_packets() {
            let (path, ray) = camera_subpath::start::<W8>(ctx, &self.job.sampling, at);
            paths.push_lanes(&path, keep);
            self.rays.push_lanes(&ray.packet(), keep);
        }
        sink.out.rays.camera += self.rays.len() as u64;
        let mut first = true;
        while !self.rays.is_empty() {
            if self.job.stopped() {
                return None;
            }
            if !first {
                sink.out.rays.bounce += self.rays.len() as u64;
            }
            first = false;
            self.intersect();
            self.next_rays.clear();
            next.clear();
            self.queue.clear();
            self.ends.clear();
            for k in 0..self.rays.num_packets() {
                let packet = &self.rays.packets()[k];
                let p = &mut paths.packets_mut()[k];
                let hit = self.hits[k];
                let step = camera_subpath::step::<W8>(
                    ctx,
                    p,
                    &Rays::of(packet),
                    (hit.prim, hit.t),
                    packet.active,
                );
                self.camera_vertex(&step, sink);
                if !light.is_empty() {
                    let z = &step.vertex;
                    vertex::push_lanes(self.ends, &z.end, z.joinable.bitmask());
                }
                let alive = step.alive.bitmask();
                self.next_rays.push_lanes(&step.next.packet(), alive);
                next.push_lanes(p, alive);
            }
            self.joins(light);
            self.queue.resolve(self.job.tracer, sink, false);
            std::mem::swap(paths, next);
            std::mem::swap(self.rays, self.next_rays);
        }
        Some(())
    }

    /// The strategies other than joins that end at one packet's camera vertices.
    #[inline(always)]
    fn camera_vertex(&mut self, step: &camera_subpath::Step<W8>, sink: &mut Sink) {
        let ctx = self.ctx;
        let z = &step.vertex;
        let mut escaped = step.escaped.bitmask();
        if escaped != 0 {
            let bg = ctx.scene.background();
            let v = step.escaped_beta.mul_v(V3::broadcast(bg.x, bg.y, bg.z));
            let s = strategy::<W8>(I::<W8>::splat(0), step.escaped_depth + I::<W8>::splat(2));
            while escaped != 0 {
                let l = escaped.trailing_zeros() as usize;
                escaped &= escaped - 1;
                let (slot, v) = (z.end.slot.lane(l) as u32, vec3::<W8>(v, l));
                sink.out.values[slot as usize] += v;
                if v != Vec3::ZERO {
                    sink.keep(s.lane(l) as u32, slot, false, v, v);
                }
            }
        }
        let t = z.end.depth + I::<W8>::splat(1);
        let lit = z.surface & z.light.gt(I::<W8>::splat(-1));
        if lit.any() {
            let (v, raw) = connect::emitter::<W8>(ctx, z, lit);
            let s = strategy::<W8>(I::<W8>::splat(0), t);
            let mut bits = lit.bitmask();
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let slot = z.end.slot.lane(l) as u32;
                sink.out.values[slot as usize] += vec3::<W8>(v, l);
                sink.keep(
                    s.lane(l) as u32,
                    slot,
                    false,
                    vec3::<W8>(v, l),
                    vec3::<W8>(raw, l),
                );
            }
        }
        let nee = z.joinable & z.drew;
        if nee.any() {
            let c = connect::next_event::<W8>(ctx, z, nee);
            self.queue
                .push(&c, z.end.slot, strategy::<W8>(I::<W8>::splat(1), t));
        }
    }

    /// The wave's camera vertices joined to their samples' light vertices: the pairs in
    /// order (by camera vertex, then light vertex), eight at a time.
    fn joins(&mut self, light: Grouped) {
        let max_depth = self.ctx.cfg.max_depth;
        let blank = VertexRecord::default();
        let mut pairs = [(&blank, &blank); LANES];
        let mut n = 0;
        for z in self.ends.iter() {
            for y in light.usable(z.slot(), z.depth(), max_depth) {
                pairs[n] = (z, y);
                n += 1;
                if n == LANES {
                    join_pairs(self.ctx, self.queue, &pairs, n);
                    n = 0;
                }
            }
        }
        if n > 0 {
            join_pairs(self.ctx, self.queue, &pairs, n);
        }
    }
}

/// The first `n` of `pairs` (camera vertex, light vertex) joined, one a lane, and queued.
#[inline(always)]
fn join_pairs(
    ctx: Ctx,
    queue: &mut Queue,
    pairs: &[(&VertexRecord, &VertexRecord); LANES],
    n: usize,
) {
    let row = |l: usize| pairs[if l < n { l } else { 0 }];
    let z = vertex::gather(std::array::from_fn(|l| row(l).0));
    let y = vertex::gather(std::array::from_fn(|l| row(l).1));
    let z_bsdf = ctx.scene.bsdfs::<W8>(z.material);
    let m = <M<W8> as Mask>::from_bitmask((1u32 << n) - 1);
    let c = connect::join::<W8>(ctx, (&z, &z_bsdf), &y, m);
    let one = I::<W8>::splat(1);
    queue.push(&c, z.slot, strategy::<W8>(y.depth + one, z.depth + one));
}
