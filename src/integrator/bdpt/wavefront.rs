//! The wavefront light tracer and BDPT: all samples of a tile advance together, eight at a
//! time. Light subpaths first, in waves, each vertex splatted to the camera as it is made;
//! their vertices grouped by sample; then camera subpaths, in waves, each vertex joined to
//! its sample's light vertices eight camera vertices at a time. All shadow rays of a wave
//! are one batch for the tracer, and every sample's contributions arrive in the order the
//! reference makes them.

use std::cell::RefCell;

use glam::Vec3;
use neumann_kernels::{Hit8, LANES, Ray8, RayBatch};

use super::camera_subpath::{self, CameraPath, CameraVertex};
use super::connect::{self, strategy};
use super::light_subpath::{self, LightPath, LightVertex};
use super::pending::{Queue, Sink, vec3};
use super::{BdptConfig, Ctx};
use crate::integrator::mis::SubpathMis;
use crate::integrator::pt::SampleAt;
use crate::integrator::wave::{Packets, packed_struct};
use crate::integrator::{Splat, TileJob, TileSamples};
use crate::lanes::{I, Int, M, Mask, Real, V3, W1, W8, lanes, lanes64};
use crate::spawn::Rays;

packed_struct!(SubpathMis<W8> { dvcm, dvc });

packed_struct!(LightPath<W8> {
    slot,
    rng,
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
    rng,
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
    samples: Vec<SampleAt>,
    light_paths: Packets<LightPath<W8>>,
    next_light: Packets<LightPath<W8>>,
    camera_paths: Packets<CameraPath<W8>>,
    next_camera: Packets<CameraPath<W8>>,
    rays: RayBatch,
    next_rays: RayBatch,
    hits: Vec<Hit8>,
    queue: Queue,
    /// Light vertices as stored (wave by wave), then grouped by sample, and where each
    /// sample's start.
    stored: Vec<LightVertex<W1>>,
    vertices: Vec<LightVertex<W1>>,
    starts: Vec<u32>,
    splats: Vec<(u32, Splat)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Renders `job`'s samples by light tracing or BDPT into `out` (reset first). `None` if
/// the render was stopped (checked between waves).
pub fn render_tile(job: &TileJob, cfg: &BdptConfig, out: &mut TileSamples) -> Option<()> {
    out.reset(job.tile, job.first, job.n);
    out.light_paths = job.slots() as u64;
    if job.scene.lights().is_empty() && cfg.light_only {
        return Some(());
    }
    let ctx = Ctx {
        scene: job.scene,
        cfg,
    };
    SCRATCH.with(|sc| {
        let sc = &mut *sc.borrow_mut();
        sc.samples.clear();
        sc.samples.extend(job.samples());
        sc.splats.clear();
        sc.stored.clear();
        let mut sink = Sink {
            out,
            record: cfg.record_strategies,
            splats: &mut sc.splats,
        };
        let mut w = Waves {
            ctx,
            job,
            samples: &sc.samples,
            rays: &mut sc.rays,
            next_rays: &mut sc.next_rays,
            hits: &mut sc.hits,
            queue: &mut sc.queue,
        };
        if !job.scene.lights().is_empty() {
            w.light(
                &mut sc.light_paths,
                &mut sc.next_light,
                &mut sc.stored,
                &mut sink,
            )?;
        }
        if !cfg.light_only {
            group(&sc.stored, &mut sc.vertices, &mut sc.starts, job.slots());
            let light = Grouped {
                vertices: &sc.vertices,
                starts: &sc.starts,
            };
            w.camera(&mut sc.camera_paths, &mut sc.next_camera, light, &mut sink)?;
        }
        sink.finish(job.slots());
        Some(())
    })
}

/// Groups light vertices by sample (a stable counting sort: each sample's stay in depth
/// order, as they were stored wave by wave).
fn group(
    stored: &[LightVertex<W1>],
    vertices: &mut Vec<LightVertex<W1>>,
    starts: &mut Vec<u32>,
    slots: usize,
) {
    starts.clear();
    starts.resize(slots + 1, 0);
    for v in stored {
        starts[v.slot as usize + 1] += 1;
    }
    for i in 0..slots {
        starts[i + 1] += starts[i];
    }
    vertices.clear();
    vertices.resize(stored.len(), LightVertex::default());
    let mut at = starts[..slots].to_vec();
    for v in stored {
        let k = &mut at[v.slot as usize];
        vertices[*k as usize] = *v;
        *k += 1;
    }
}

/// Each sample's light vertices, in depth order.
#[derive(Clone, Copy)]
struct Grouped<'a> {
    vertices: &'a [LightVertex<W1>],
    starts: &'a [u32],
}

impl Grouped<'_> {
    /// How many of each lane's sample's light vertices a camera vertex of depth `depth`
    /// can join: those that keep the path within `max_depth` segments.
    #[inline(always)]
    fn usable(&self, slots: I<W8>, depth: I<W8>, max_depth: u32, m: M<W8>) -> [u32; LANES] {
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
                Some(y) if y.depth > room => {
                    run.iter().position(|y| y.depth > room).unwrap_or(0) as u32
                }
                _ => run.len() as u32,
            }
        })
    }

    /// Light vertex `k` of each lane's sample (lanes without one take the first vertex).
    #[inline(always)]
    fn fetch(&self, slots: I<W8>, k: u32, has: u32) -> LightVertex<W8> {
        let idx: [usize; LANES] = std::array::from_fn(|l| {
            if has & (1 << l) != 0 {
                self.starts[slots.lane(l) as usize] as usize + k as usize
            } else {
                0
            }
        });
        let y = |l: usize| &self.vertices[idx[l]];
        let f = |g: fn(&LightVertex<W1>) -> f32| lanes::<W8>(|l| g(y(l)));
        LightVertex {
            slot: slots,
            x: V3::new(f(|y| y.x.x), f(|y| y.x.y), f(|y| y.x.z)),
            n: V3::new(f(|y| y.n.x), f(|y| y.n.y), f(|y| y.n.z)),
            err: f(|y| y.err),
            wi: V3::new(f(|y| y.wi.x), f(|y| y.wi.y), f(|y| y.wi.z)),
            beta: V3::new(f(|y| y.beta.x), f(|y| y.beta.y), f(|y| y.beta.z)),
            material: I::<W8>::from_fn(|l| y(l).material),
            mis: SubpathMis {
                dvcm: lanes64::<W8>(|l| y(l).mis.dvcm),
                dvc: lanes64::<W8>(|l| y(l).mis.dvc),
            },
            depth: I::<W8>::from_fn(|l| y(l).depth),
        }
    }
}

/// Lane `l` of a light vertex, for storing.
#[inline(always)]
fn lane_of(v: &LightVertex<W8>, l: usize) -> LightVertex<W1> {
    let v3 = |v: crate::lanes::V<W8>| crate::lanes::V3::new(v.x.lane(l), v.y.lane(l), v.z.lane(l));
    LightVertex {
        slot: v.slot.lane(l),
        x: v3(v.x),
        n: v3(v.n),
        err: v.err.lane(l),
        wi: v3(v.wi),
        beta: v3(v.beta),
        material: v.material.lane(l),
        mis: SubpathMis {
            dvcm: v.mis.dvcm.lane(l),
            dvc: v.mis.dvc.lane(l),
        },
        depth: v.depth.lane(l),
    }
}

/// A tile's waves: their rays, hits and shadow rays.
struct Waves<'a> {
    ctx: Ctx<'a>,
    job: &'a TileJob<'a>,
    samples: &'a [SampleAt],
    rays: &'a mut RayBatch,
    next_rays: &'a mut RayBatch,
    hits: &'a mut Vec<Hit8>,
    queue: &'a mut Queue,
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
        stored: &mut Vec<LightVertex<W1>>,
        sink: &mut Sink,
    ) -> Option<()> {
        let ctx = self.ctx;
        paths.clear();
        self.rays.clear();
        self.queue.clear();
        for chunk in self.samples.chunks(LANES) {
            let at = |l: usize| chunk[l.min(chunk.len() - 1)];
            let (start, path, ray) = light_subpath::start::<W8>(ctx, self.job.seed, at);
            let valid = (1u32 << chunk.len()) - 1;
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
                let mut p = paths.packets()[k];
                let hit = self.hits[k];
                let step = light_subpath::step::<W8>(
                    ctx,
                    &mut p,
                    &Rays::of(packet),
                    (hit.prim, hit.t),
                    packet.active,
                );
                let v = &step.vertex;
                if !ctx.cfg.light_only {
                    let mut bits = step.stored.bitmask();
                    while bits != 0 {
                        let l = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        stored.push(lane_of(v, l));
                    }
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
                next.push_lanes(&p, alive);
            }
            self.queue.resolve(self.job.tracer, sink, true);
            std::mem::swap(paths, next);
            std::mem::swap(self.rays, self.next_rays);
            sink.out.rays.light += self.rays.len() as u64;
        }
        Some(())
    }

    /// Every sample's camera subpath, wave by wave: emitter hits and the background
    /// (strategies (0, t)) at once, next-event estimates (1, t) and joins (s, t) after the
    /// wave's shadow rays.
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
        for chunk in self.samples.chunks(LANES) {
            let at = |l: usize| chunk[l.min(chunk.len() - 1)];
            let (path, ray) = camera_subpath::start::<W8>(ctx, self.job.seed, at);
            let keep = (1u32 << chunk.len()) - 1;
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
            for k in 0..self.rays.num_packets() {
                let packet = &self.rays.packets()[k];
                let mut p = paths.packets()[k];
                let hit = self.hits[k];
                let step = camera_subpath::step::<W8>(
                    ctx,
                    &mut p,
                    &Rays::of(packet),
                    (hit.prim, hit.t),
                    packet.active,
                );
                self.camera_vertex(&step, light, sink);
                let alive = step.alive.bitmask();
                self.next_rays.push_lanes(&step.next.packet(), alive);
                next.push_lanes(&p, alive);
            }
            self.queue.resolve(self.job.tracer, sink, false);
            std::mem::swap(paths, next);
            std::mem::swap(self.rays, self.next_rays);
        }
        Some(())
    }

    /// The strategies ending at one packet's camera vertices.
    #[inline(always)]
    fn camera_vertex(&mut self, step: &camera_subpath::Step<W8>, light: Grouped, sink: &mut Sink) {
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
                let (slot, v) = (z.slot.lane(l) as u32, vec3::<W8>(v, l));
                sink.out.values[slot as usize] += v;
                if v != Vec3::ZERO {
                    sink.keep(s.lane(l) as u32, slot, false, v, v);
                }
            }
        }
        let t = z.depth + I::<W8>::splat(1);
        let lit = z.surface & z.light.gt(I::<W8>::splat(-1));
        if lit.any() {
            let (v, raw) = connect::emitter::<W8>(ctx, z, lit);
            let s = strategy::<W8>(I::<W8>::splat(0), t);
            let mut bits = lit.bitmask();
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let slot = z.slot.lane(l) as u32;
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
                .push(&c, z.slot, strategy::<W8>(I::<W8>::splat(1), t));
        }
        if z.joinable.any() && !light.vertices.is_empty() {
            self.joins(z, t, light);
        }
    }

    /// Camera vertices `z` joined to their samples' light vertices, the `k`-th of each
    /// lane's at once.
    #[inline(always)]
    fn joins(&mut self, z: &CameraVertex<W8>, t: I<W8>, light: Grouped) {
        let counts = light.usable(z.slot, z.depth, self.ctx.cfg.max_depth, z.joinable);
        let most = counts.iter().copied().max().unwrap_or(0);
        for k in 0..most {
            let has = (0..LANES).fold(0u32, |b, l| b | ((counts[l] > k) as u32) << l);
            let y = light.fetch(z.slot, k, has);
            let m = <M<W8> as Mask>::from_bitmask(has);
            let c = connect::join::<W8>(self.ctx, z, &y, m);
            self.queue
                .push(&c, z.slot, strategy::<W8>(y.depth + I::<W8>::splat(1), t));
        }
    }
}
