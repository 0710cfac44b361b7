//! The path tracer: camera → light, with next-event estimation toward sphere lights
//! combined with BSDF sampling by multiple importance sampling (power heuristic), Russian
//! roulette and a maximum path length.
//!
//! Paths advance in waves: all live paths of a tile are one batch of rays for the tracer,
//! all their shadow rays another; paths that end are compacted out, so packets stay full.
//! The wave's next-event light samples are taken together after its vertices, eight at a
//! time in SIMD lanes when the tracer asks for it (the packet backend), bit-identical to
//! one at a time.
//! Every path owns its random stream, so a path's result does not depend on which other
//! paths share its wave — and the image does not depend on the backend or thread count.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;
use neumann_kernels::{Hit, RayBatch};

use super::{RayCounts, Tile, TileSamples, occlude_wave, retain_flagged, shadow_ray, spawn};
use crate::light::LightSample;
use crate::material::{Sampling, Transport};
use crate::num::positive;
use crate::rng::Rng;
use crate::sampling::power_heuristic;
use crate::scene::Scene;
use crate::tracer::Tracer;

/// Path-tracer settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PtConfig {
    /// Longest path, in segments (1: the camera sees an emitter directly).
    pub max_depth: u32,
    /// Next-event estimation; off gives the paper's estimator (a path scores only when it
    /// hits an emitter).
    pub nee: bool,
    /// How non-delta BSDFs draw directions.
    pub sampling: Sampling,
    /// Russian roulette starts at this many segments.
    pub rr_start: u32,
}

impl Default for PtConfig {
    fn default() -> Self {
        PtConfig {
            max_depth: 16,
            nee: true,
            sampling: Sampling::Importance,
            rr_start: 3,
        }
    }
}

/// One path in flight.
#[derive(Clone, Debug)]
struct Path {
    /// Index into the tile's sample values.
    slot: u32,
    rng: Rng,
    /// Throughput: product of BSDF weights so far.
    beta: Vec3,
    /// Segments traced before the ray in flight.
    depth: u32,
    /// For MIS at an emitter hit: the BSDF density of the ray in flight, whether it came
    /// from a delta BSDF, the vertex it left, and the light that vertex lies on.
    prev_pdf: f32,
    prev_delta: bool,
    prev_x: Vec3,
    prev_light: u32,
}

/// `prev_light` of a vertex that is not on a light.
const NO_LIGHT: u32 = u32::MAX;

#[inline]
fn light_id(l: Option<usize>) -> u32 {
    l.map_or(NO_LIGHT, |j| j as u32)
}

/// A next-event estimate waiting for its light sample: the shading point, and the path
/// state it needs (the throughput before the vertex scatters).
#[derive(Clone, Copy, Debug)]
struct NextEvent {
    slot: u32,
    x: Vec3,
    n: Vec3,
    err: f32,
    wo: Vec3,
    beta: Vec3,
    prim: u32,
    light: u32,
    u: [f32; 2],
}

/// A pending next-event contribution, added if its shadow ray is unblocked.
#[derive(Clone, Copy, Debug)]
struct Pending {
    slot: u32,
    value: Vec3,
}

/// Renders samples `first .. first + n` of every pixel of `tile` into `out` (reset first).
/// Returns `None` if `stop` was raised (checked between waves); the samples of an
/// unfinished tile are to be discarded.
#[allow(clippy::too_many_arguments)]
pub fn render_tile(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &PtConfig,
    tile: Tile,
    first: u32,
    n: u32,
    seed: u64,
    stop: &AtomicBool,
    out: &mut TileSamples,
) -> Option<()> {
    SCRATCH.with(|sc| {
        render_tile_in(
            scene,
            tracer,
            cfg,
            tile,
            first,
            n,
            seed,
            stop,
            &mut sc.borrow_mut(),
            out,
        )
    })
}

/// The buffers of one tile's waves, kept by each worker thread from tile to tile, so that no
/// tile pays page faults and reallocation copies for them.
#[derive(Default)]
struct Scratch {
    paths: Vec<Path>,
    rays: RayBatch,
    next_rays: RayBatch,
    hits: Vec<Hit>,
    alive: Vec<bool>,
    shadow_rays: RayBatch,
    pending: Vec<Pending>,
    events: Vec<NextEvent>,
    /// The light samples of a wave's next events, and whether each exists.
    samples: Vec<LightSample>,
    sampled: Vec<bool>,
    blocked: Vec<bool>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

#[allow(clippy::too_many_arguments)]
fn render_tile_in(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &PtConfig,
    tile: Tile,
    first: u32,
    n: u32,
    seed: u64,
    stop: &AtomicBool,
    sc: &mut Scratch,
    out: &mut TileSamples,
) -> Option<()> {
    let width = scene.camera().width;
    out.reset(tile, first, n);
    sc.paths.clear();
    sc.rays.clear();
    let (paths, rays) = (&mut sc.paths, &mut sc.rays);
    for py in 0..tile.h {
        for px in 0..tile.w {
            let (x, y) = (tile.x0 + px, tile.y0 + py);
            let pixel = y as u64 * width as u64 + x as u64;
            for k in 0..n {
                let slot = (py * tile.w + px) * n + k;
                let mut rng = Rng::stream(seed, pixel, (first + k) as u64);
                let (o, d) = scene
                    .camera()
                    .ray(x as f32 + rng.f32(), y as f32 + rng.f32());
                rays.push(neumann_kernels::Ray::new(o, d, 0.0, f32::INFINITY));
                paths.push(Path {
                    slot,
                    rng,
                    beta: Vec3::ONE,
                    depth: 0,
                    prev_pdf: 0.0,
                    prev_delta: true,
                    prev_x: o,
                    prev_light: NO_LIGHT,
                });
            }
        }
    }
    let mut counts = RayCounts {
        camera: rays.len() as u64,
        ..Default::default()
    };
    trace(scene, tracer, cfg, sc, &mut out.values, &mut counts, stop)?;
    out.rays = counts;
    Some(())
}

#[allow(clippy::too_many_arguments)]
fn trace(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &PtConfig,
    sc: &mut Scratch,
    values: &mut [Vec3],
    counts: &mut RayCounts,
    stop: &AtomicBool,
) -> Option<()> {
    let Scratch {
        paths,
        rays,
        next_rays,
        hits,
        alive,
        shadow_rays,
        pending,
        events,
        samples,
        sampled,
        blocked,
    } = sc;
    events.clear();
    let lanes = tracer.shade_in_lanes();
    let mut first_wave = true;
    while !paths.is_empty() {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        if !first_wave {
            counts.bounce += rays.len() as u64;
        }
        first_wave = false;
        hits.clear();
        hits.resize(rays.len(), Hit::none(0.0));
        tracer.intersect(rays, hits);
        alive.clear();
        next_rays.clear();
        shadow_rays.clear();
        pending.clear();
        // Paths are updated in place and compacted after the wave (moving them one by one
        // while their fields are being written stalls on store forwarding).
        for (i, p) in paths.iter_mut().enumerate() {
            let next = step(scene, cfg, p, rays, hits[i], i, values, events);
            alive.push(next.is_some());
            if let Some(r) = next {
                next_rays.push(r);
            }
        }
        retain_flagged(paths, alive);
        lights_sample(scene, events, lanes, samples, sampled);
        next_events(scene, cfg, events, samples, sampled, shadow_rays, pending);
        events.clear();
        if !shadow_rays.is_empty() {
            occlude_wave(tracer, shadow_rays, blocked, counts);
            for (q, &b) in pending.iter().zip(blocked.iter()) {
                if !b {
                    values[q.slot as usize] += q.value;
                }
            }
        }
        std::mem::swap(rays, next_rays);
    }
    Some(())
}

/// One vertex of path `p`: its hit of ray `i`, emission, next-event estimation and the next
/// direction. Returns the next ray, or `None` when the path ends.
#[allow(clippy::too_many_arguments)]
#[inline]
fn step(
    scene: &Scene,
    cfg: &PtConfig,
    p: &mut Path,
    rays: &RayBatch,
    hit: Hit,
    i: usize,
    values: &mut [Vec3],
    events: &mut Vec<NextEvent>,
) -> Option<neumann_kernels::Ray> {
    let lights = scene.lights();
    let ray = rays.get(i);
    let slot = p.slot as usize;
    if !hit.is_hit() {
        values[slot] += p.beta * scene.background();
        return None;
    }
    let depth = p.depth + 1;
    let s = scene.surface(hit.prim, ray.origin, ray.dir, hit.t);
    let wo = -ray.dir;
    // Emission, weighted against the light sampling that could have found it.
    if let Some(j) = s.light {
        let le = lights.get(j).emission;
        let w = if cfg.nee && !p.prev_delta && p.depth > 0 {
            let pl = if p.prev_light == j as u32 {
                0.0
            } else {
                lights.pdf(j, p.prev_x, s.x)
            };
            power_heuristic(p.prev_pdf, pl)
        } else {
            1.0
        };
        values[slot] += p.beta * le * w;
    }
    if depth >= cfg.max_depth {
        return None;
    }
    let mat = scene.material_of(hit.prim);
    // Next-event estimation: the light and its sample are drawn here, the sample is
    // taken for the whole wave by `next_events`.
    if cfg.nee && !mat.is_delta() && !lights.is_empty() {
        let j = lights.choose(p.rng.f32());
        let u = [p.rng.f32(), p.rng.f32()];
        if s.light != Some(j) {
            events.push(NextEvent {
                slot: p.slot,
                x: s.x,
                n: s.n,
                err: s.err,
                wo,
                beta: p.beta,
                prim: hit.prim,
                light: j as u32,
                u,
            });
        }
    }
    // Continue the path.
    let bs = mat.sample(wo, s.n, &mut p.rng, cfg.sampling, Transport::Radiance)?;
    p.beta *= bs.weight;
    if depth >= cfg.rr_start {
        let q = p.beta.max_element().min(0.95);
        if p.rng.f32() >= q {
            return None;
        }
        p.beta /= q;
    }
    if !positive(p.beta.max_element()) {
        return None;
    }
    p.depth = depth;
    p.prev_pdf = bs.pdf;
    p.prev_delta = bs.delta;
    p.prev_x = s.x;
    p.prev_light = light_id(s.light);
    Some(spawn(s.x, s.n, s.err, bs.wi))
}

/// Samples the lights of a wave's next-event estimates, eight at a time in SIMD lanes if
/// `lanes` (bit-identical to one at a time).
fn lights_sample(
    scene: &Scene,
    events: &[NextEvent],
    lanes: bool,
    samples: &mut Vec<LightSample>,
    sampled: &mut Vec<bool>,
) {
    scene.lights().sample_each(
        events.len(),
        lanes,
        |i| (events[i].light as usize, events[i].x, events[i].u),
        samples,
        sampled,
    );
}

/// Queues the non-zero next-event contributions of a wave for their shadow rays, in order.
fn next_events(
    scene: &Scene,
    cfg: &PtConfig,
    events: &[NextEvent],
    samples: &[LightSample],
    sampled: &[bool],
    shadow_rays: &mut RayBatch,
    pending: &mut Vec<Pending>,
) {
    for ((e, ls), _) in events
        .iter()
        .zip(samples)
        .zip(sampled)
        .filter(|(_, ok)| **ok)
    {
        let mat = scene.material_of(e.prim);
        let Some((f, pb, _)) = mat.eval_pdfs(e.wo, ls.wi, e.n, cfg.sampling) else {
            continue;
        };
        let w = power_heuristic(ls.pdf, pb);
        let value = e.beta * f * ls.emission * (ls.wi.dot(e.n).abs() * w / ls.pdf);
        let err_y = scene.lights().point_err(e.light as usize, ls.point);
        if value.max_element() > 0.0
            && let Some(r) = shadow_ray(e.x, e.n, e.err, ls.point, err_y)
        {
            shadow_rays.push(r);
            pending.push(Pending {
                slot: e.slot,
                value,
            });
        }
    }
}
