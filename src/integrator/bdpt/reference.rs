//! The reference light tracer and BDPT: one sample at a time, in pbrt-v4's order: the
//! camera subpath, the light subpath, then every strategy (s, t), each shadow ray traced as
//! it is made.

use std::cell::RefCell;

use glam::Vec3;

use super::camera_subpath::{self, CameraVertex};
use super::connect::{self, Contribution, strategy};
use super::light_subpath::{self, LightStart};
use super::pending::Sink;
use super::vertex::SubpathVertex;
use super::{BdptConfig, Ctx};
use crate::integrator::pt::SampleAt;
use crate::integrator::{TileJob, TileSamples, strategy_index};
use crate::lanes::W1;

/// Each worker's buffers: one sample's subpaths, and the tile's splats.
#[derive(Default)]
struct Scratch {
    camera: Vec<CameraVertex<W1>>,
    light: Vec<SubpathVertex<W1>>,
    splats: Vec<(u32, crate::integrator::Splat)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Renders `job`'s samples by light tracing or BDPT into `out` (reset first). `None` if
/// the render was stopped.
pub fn render_tile(job: &TileJob, cfg: &BdptConfig, out: &mut TileSamples) -> Option<()> {
    let Some(ctx) = Ctx::begin_tile(job, cfg, out) else {
        return Some(());
    };
    SCRATCH.with(|sc| {
        let sc = &mut *sc.borrow_mut();
        let mut sink = Sink::new(&ctx, out, &mut sc.splats);
        sink.splats.clear();
        for at in job.samples() {
            if at.slot % job.n == 0 && job.stopped() {
                return None;
            }
            let escaped = if cfg.light_only {
                None
            } else {
                camera_subpath(ctx, job, at, &mut sc.camera, sink.out)
            };
            let start = light_subpath(ctx, job, at, &mut sc.light, sink.out);
            let sample = Sample {
                ctx,
                job,
                at,
                camera: &sc.camera,
                light: &sc.light,
            };
            sample.strategies(start, escaped, &mut sink);
        }
        sink.finish(job.slots());
        Some(())
    })
}

/// Traces sample `at`'s camera subpath into `vertices`; if it leaves the scene, its
/// throughput and depth then.
fn camera_subpath(
    ctx: Ctx,
    job: &TileJob,
    at: SampleAt,
    vertices: &mut Vec<CameraVertex<W1>>,
    out: &mut TileSamples,
) -> Option<(Vec3, i32)> {
    vertices.clear();
    let (mut p, mut ray) = camera_subpath::start::<W1>(ctx, &job.sampling, |_| at);
    out.rays.camera += 1;
    loop {
        let hit = job.tracer.intersect_one(&ray.ray());
        let prim = if hit.is_hit() { hit.prim as i32 } else { -1 };
        let step = camera_subpath::step::<W1>(ctx, &mut p, &ray, (prim, hit.t), true);
        if step.escaped {
            return Some((step.escaped_beta.into(), step.escaped_depth));
        }
        if step.vertex.surface {
            vertices.push(step.vertex);
        }
        if !step.alive {
            return None;
        }
        ray = step.next;
        out.rays.bounce += 1;
    }
}

/// Traces sample `at`'s light subpath into `vertices` (its non-delta vertices) and
/// returns its start.
fn light_subpath(
    ctx: Ctx,
    job: &TileJob,
    at: SampleAt,
    vertices: &mut Vec<SubpathVertex<W1>>,
    out: &mut TileSamples,
) -> Option<LightStart<W1>> {
    vertices.clear();
    if ctx.scene.lights().is_empty() {
        return None;
    }
    let (start, mut p, mut ray) = light_subpath::start::<W1>(ctx, &job.sampling.sampler, |_| at);
    if !start.ok || ctx.cfg.max_depth < 2 {
        return Some(start);
    }
    out.rays.light += 1;
    loop {
        let hit = job.tracer.intersect_one(&ray.ray());
        let prim = if hit.is_hit() { hit.prim as i32 } else { -1 };
        let step = light_subpath::step::<W1>(ctx, &mut p, &ray, (prim, hit.t), true);
        if step.stored {
            vertices.push(step.vertex);
        }
        if !step.alive {
            return Some(start);
        }
        ray = step.next;
        out.rays.light += 1;
    }
}

/// One sample's subpaths.
struct Sample<'a> {
    ctx: Ctx<'a>,
    job: &'a TileJob<'a>,
    at: SampleAt,
    camera: &'a [CameraVertex<W1>],
    light: &'a [SubpathVertex<W1>],
}

impl Sample<'_> {
    /// Every strategy of the sample, by t and then by s.
    fn strategies(
        &self,
        start: Option<LightStart<W1>>,
        escaped: Option<(Vec3, i32)>,
        sink: &mut Sink,
    ) {
        let (ctx, slot) = (self.ctx, self.at.slot);
        // t = 1: the light point and every light vertex seen by the camera.
        if let Some(start) = start {
            let c = connect::light_point::<W1>(ctx, &start);
            self.add(sink, &c, true, strategy_index(1, 1) as u32);
        }
        for y in self.light {
            let c = connect::to_camera::<W1>(ctx, y, true);
            self.add(sink, &c, true, strategy::<W1>(y.depth + 1, 1) as u32);
        }
        if ctx.cfg.light_only {
            return;
        }
        for z in self.camera {
            let t = z.end.depth + 1;
            if z.light >= 0 {
                let (v, raw) = connect::emitter::<W1>(ctx, z, true);
                let s = strategy::<W1>(0, t) as u32;
                sink.out.values[slot as usize] += Vec3::from(v);
                sink.keep(s, slot, false, v.into(), raw.into());
            }
            if !z.joinable {
                continue;
            }
            if z.drew {
                let c = connect::next_event::<W1>(ctx, z, true);
                self.add(sink, &c, false, strategy::<W1>(1, t) as u32);
            }
            let room = ctx.cfg.max_depth as i32 - z.end.depth - 1;
            for y in self.light.iter().take_while(|y| y.depth <= room) {
                let c = connect::join::<W1>(ctx, (&z.end, &z.bsdf), y, true);
                self.add(sink, &c, false, strategy::<W1>(y.depth + 1, t) as u32);
            }
        }
        if let Some((beta, depth)) = escaped {
            // Only camera subpaths see the background.
            let v = beta * ctx.scene.background();
            sink.out.values[slot as usize] += v;
            if v != Vec3::ZERO {
                sink.keep(strategy::<W1>(0, depth + 2) as u32, slot, false, v, v);
            }
        }
    }

    /// Adds contribution `c` of strategy `s` if its shadow ray is unblocked.
    fn add(&self, sink: &mut Sink, c: &Contribution<W1>, splat: bool, s: u32) {
        if !c.ok {
            return;
        }
        sink.out.rays.shadow += 1;
        if self.job.tracer.occluded_one(&c.ray.ray()) {
            return;
        }
        let value = Vec3::from(c.value);
        if splat {
            sink.splat(self.at.slot, (&c.raster, 0), value, c.weight, s);
        } else {
            sink.sample(self.at.slot, value, c.weight, s);
        }
    }
}
