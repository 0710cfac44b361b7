//! Light tracing and bidirectional path tracing.
//!
//! Every pixel sample traces one light subpath (from a sphere light: a uniform point on it,
//! a cosine-distributed direction from either face — emitters are two-sided — or from the
//! outer face only where the inner one cannot be seen, [`crate::light::Lights::outward_only`])
//! and, for BDPT, one camera subpath, and joins them into every path of 1..=`max_depth` segments:
//!
//! * (0, t): the camera subpath hits an emitter;
//! * (1, t): next-event estimation from a camera vertex;
//! * (s, 1): a light subpath vertex (or the light point itself, s = 1) connected to the
//!   pinhole camera and splatted onto the pixel it projects to;
//! * (s, t), s, t >= 2: a light vertex joined to a camera vertex.
//!
//! Connections never pass through a delta (mirror, glass) vertex. Each contribution is
//! weighted by [`super::mis`] (power, balance or the paper's uniform weighting), from running
//! quantities stored with the vertices, so a connection costs O(1). Light tracing alone
//! (`--method lt`) uses only the (s, 1) strategies, unweighted; it cannot make paths whose
//! first camera vertex is specular (a surface seen in a mirror through a pinhole), nor see
//! the background.
//!
//! Light subpaths are traced first, in waves, for all samples of a tile; then camera
//! subpaths, in waves; all shadow rays of a wave (next-event, connections, camera splats) are
//! one batch for the tracer, so they travel in full packets.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;
use neumann_kernels::{Hit, Ray, RayBatch};

use super::mis::{self, MisMode, SubpathMis};
use super::{
    Splat, StrategyRecord, Tile, TileSamples, occlude_wave, retain_flagged, shadow_ray, spawn,
    strategy_index,
};
use crate::light::LightSample;
use crate::material::{Material, Sampling, Transport};
use crate::rng::Rng;
use crate::sampling::{cosine_hemisphere, to_world, uniform_sphere};
use crate::scene::Scene;
use crate::tracer::Tracer;

/// Settings of light tracing and BDPT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BdptConfig {
    /// Longest path, in segments (the same meaning as for the path tracer).
    pub max_depth: u32,
    pub mis: MisMode,
    pub sampling: Sampling,
    /// Russian roulette starts at this many segments (on both subpaths).
    pub rr_start: u32,
    /// Light tracing only: the (s, 1) strategies, unweighted.
    pub light_only: bool,
    /// Keep every contribution with its strategy (for per-strategy images).
    pub record_strategies: bool,
}

impl Default for BdptConfig {
    fn default() -> Self {
        BdptConfig {
            max_depth: 16,
            mis: MisMode::Power,
            sampling: Sampling::Importance,
            rr_start: 3,
            light_only: false,
            record_strategies: false,
        }
    }
}

/// Tag mixed into the seed of light subpaths, so they do not share streams with camera
/// subpaths.
const LIGHT_STREAM: u64 = 0x4c49_4748_5400_0000;

/// A stored (non-delta) light subpath vertex.
#[derive(Clone, Copy, Debug)]
struct LightVertex {
    slot: u32,
    x: Vec3,
    n: Vec3,
    err: f32,
    /// Toward the previous vertex of the light subpath.
    wi: Vec3,
    /// Throughput up to this vertex (its own BSDF not included).
    beta: Vec3,
    prim: u32,
    mis: SubpathMis,
    /// Segments from the light.
    depth: u32,
}

/// A light subpath in flight.
#[derive(Clone, Debug)]
struct LightPath {
    slot: u32,
    rng: Rng,
    beta: Vec3,
    /// `1 / max(β₀)`: Russian roulette weighs the throughput against the emitted one.
    rr_scale: f32,
    depth: u32,
    mis: SubpathMis,
    light: usize,
    y0: Vec3,
    cos_y0: f32,
    emission_pdf_w: f32,
}

/// A camera subpath in flight.
#[derive(Clone, Debug)]
struct CameraPath {
    slot: u32,
    rng: Rng,
    beta: Vec3,
    depth: u32,
    mis: SubpathMis,
    prev_x: Vec3,
    prev_light: Option<usize>,
    /// Distance from the eye to the origin of the first ray (the near plane).
    near_offset: f32,
}

/// A contribution waiting for its shadow ray.
#[derive(Clone, Copy, Debug)]
struct Pending {
    /// Sample slot (camera side) or pixel (splat).
    target: u32,
    splat: bool,
    value: Vec3,
    /// MIS weight applied (for unweighted strategy images).
    weight: f32,
    strategy: u32,
}

/// The buffers of one tile's waves, kept by each worker thread from tile to tile: allocating
/// them afresh cost every tile page faults and reallocation copies (about a tenth of BDPT's
/// time), like pbrt's per-thread scratch buffers.
#[derive(Default)]
struct Scratch {
    coords: Vec<(u64, u64, u32, u32)>,
    /// Light vertices as stored (wave by wave), then grouped by slot.
    stored: Vec<LightVertex>,
    vertices: Vec<LightVertex>,
    starts: Vec<u32>,
    cursor: Vec<u32>,
    light_paths: Vec<LightPath>,
    camera_paths: Vec<CameraPath>,
    wave: Wave,
}

/// One wave's rays, hits and shadow rays.
#[derive(Default)]
struct Wave {
    rays: RayBatch,
    next_rays: RayBatch,
    hits: Vec<Hit>,
    alive: Vec<bool>,
    shadow: RayBatch,
    pending: Vec<Pending>,
    blocked: Vec<bool>,
    /// Camera waves: the next-event draws of the wave (see [`nee_draws`]): the requests,
    /// their light samples (where they exist), and each vertex's request.
    nee_requests: Vec<NeeRequest>,
    nee_samples: Vec<LightSample>,
    nee_sampled: Vec<bool>,
    nee: Vec<u32>,
}

/// A camera vertex's next-event estimate, asked for before the wave is shaded.
#[derive(Clone, Copy, Debug)]
struct NeeRequest {
    light: u32,
    x: Vec3,
    u: [f32; 2],
}

/// No next-event draw for this vertex (in [`Wave::nee`]).
const NO_DRAW: u32 = u32::MAX;

/// The light chosen for a camera vertex's next-event estimate and its sample.
#[derive(Clone, Copy, Debug)]
struct NeeDraw<'a> {
    light: u32,
    sample: Option<&'a LightSample>,
}

impl Wave {
    fn clear(&mut self) {
        self.rays.clear();
        self.next_rays.clear();
        self.shadow.clear();
        self.pending.clear();
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// The image-normalised camera density per steradian of a ray at `cos` to the view axis:
/// `1 / (A cos³θ)`, `A` the image-plane area at unit distance.
#[inline]
fn camera_pdf_w(area: f32, cos: f32) -> f32 {
    1.0 / (area * cos * cos * cos)
}

/// A point seen by the camera: its pixel, the shadow ray to the near plane, and the
/// quantities the importance and MIS weights need.
struct CameraHit {
    pixel: u32,
    ray: Ray,
    /// Squared distance from the eye, cosine at the camera, unit direction toward the eye.
    dist2: f32,
    cos_cam: f32,
    to_eye: Vec3,
}

/// Projects surface point `x` (normal `n`, offset bound `err`) onto the image. `None` when
/// it falls outside the image, behind the eye, or in front of the near plane.
fn see(scene: &Scene, x: Vec3, n: Vec3, err: f32) -> Option<CameraHit> {
    let cam = &scene.camera;
    let v = x.as_dvec3() - cam.eye;
    let (px, py, depth) = cam.project(v)?;
    if depth <= cam.near {
        return None; // in front of the near plane
    }
    let d2 = v.length_squared();
    let d = d2.sqrt();
    let inv_d = 1.0 / d;
    let to_eye = (-v * inv_d).as_vec3();
    // The ray runs from x toward the eye and stops at the near plane, where camera rays
    // start (`near / cos` from the eye): geometry between the near plane and the eye is
    // invisible to the camera.
    let side = if to_eye.dot(n) >= 0.0 { err } else { -err };
    let o = x + n * side;
    let tmax = (d - cam.near * d / depth) as f32 - err;
    if !(tmax > 0.0) {
        return None;
    }
    let (w, h) = (cam.width, cam.height);
    let pixel = (py as u32).min(h - 1) * w + (px as u32).min(w - 1);
    Some(CameraHit {
        pixel,
        ray: Ray::new(o, to_eye, 0.0, tmax),
        dist2: d2 as f32,
        cos_cam: (depth * inv_d) as f32,
        to_eye,
    })
}

/// A shadow ray between two surface points, each offset off its own surface toward the
/// other by its bound.
fn join_ray(x: Vec3, nx: Vec3, ex: f32, y: Vec3, ny: Vec3, ey: f32) -> Option<Ray> {
    let d = y - x;
    let y_off = y + ny * if d.dot(ny) <= 0.0 { ey } else { -ey };
    shadow_ray(x, nx, ex, y_off, 0.0)
}

/// Renders samples `first .. first + n` of every pixel of `tile` by light tracing or BDPT.
/// `None` if `stop` was raised.
#[allow(clippy::too_many_arguments)]
pub fn render_tile(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &BdptConfig,
    tile: Tile,
    first: u32,
    n: u32,
    seed: u64,
    stop: &AtomicBool,
) -> Option<TileSamples> {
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
        )
    })
}

#[allow(clippy::too_many_arguments)]
fn render_tile_in(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &BdptConfig,
    tile: Tile,
    first: u32,
    n: u32,
    seed: u64,
    stop: &AtomicBool,
    sc: &mut Scratch,
) -> Option<TileSamples> {
    let width = scene.camera.width;
    let slots = (tile.w * tile.h * n) as usize;
    let mut out = TileSamples {
        tile,
        first,
        n,
        values: vec![Vec3::ZERO; slots],
        light_paths: slots as u64,
        ..TileSamples::default()
    };
    if scene.lights.is_empty() && cfg.light_only {
        return Some(out);
    }
    let Scratch {
        coords,
        stored,
        vertices,
        starts,
        cursor,
        light_paths,
        camera_paths,
        wave,
    } = sc;
    coords.clear();
    stored.clear();
    for py in 0..tile.h {
        for px in 0..tile.w {
            let (x, y) = (tile.x0 + px, tile.y0 + py);
            for k in 0..n {
                coords.push((y as u64 * width as u64 + x as u64, (first + k) as u64, x, y));
            }
        }
    }
    if !scene.lights.is_empty() {
        trace_light(
            scene,
            tracer,
            cfg,
            coords,
            seed,
            &mut out,
            stop,
            stored,
            light_paths,
            wave,
        )?;
    }
    if !cfg.light_only {
        // Group the stored light vertices by slot (a counting sort). They were stored wave
        // by wave, so each slot's vertices stay in depth order.
        starts.clear();
        starts.resize(slots + 1, 0);
        for v in stored.iter() {
            starts[v.slot as usize + 1] += 1;
        }
        for i in 0..slots {
            starts[i + 1] += starts[i];
        }
        vertices.clear();
        vertices.extend_from_slice(stored);
        cursor.clear();
        cursor.extend_from_slice(&starts[..slots]);
        for v in stored.iter() {
            let k = &mut cursor[v.slot as usize];
            vertices[*k as usize] = *v;
            *k += 1;
        }
        trace_camera(
            scene,
            tracer,
            cfg,
            coords,
            seed,
            vertices,
            starts,
            &mut out,
            stop,
            camera_paths,
            wave,
        )?;
    }
    Some(out)
}

/// Traces the shadow rays of a wave and adds the unblocked contributions.
fn resolve(
    tracer: &dyn Tracer,
    rays: &RayBatch,
    pending: &[Pending],
    blocked: &mut Vec<bool>,
    out: &mut TileSamples,
    record: bool,
) {
    if rays.is_empty() {
        return;
    }
    occlude_wave(tracer, rays, blocked, &mut out.rays);
    for (p, &b) in pending.iter().zip(blocked.iter()) {
        if b {
            continue;
        }
        if p.splat {
            out.splats.push(Splat {
                pixel: p.target,
                value: p.value,
            });
        } else {
            out.values[p.target as usize] += p.value;
        }
        if record {
            out.records.push(StrategyRecord {
                strategy: p.strategy,
                target: p.target,
                splat: p.splat,
                weighted: p.value,
                unweighted: if p.weight > 0.0 {
                    p.value / p.weight
                } else {
                    Vec3::ZERO
                },
            });
        }
    }
}

/// Phase one: every slot's light subpath. Splats its vertices (and its start point) to the
/// camera and returns the vertices BDPT can connect to.
#[allow(clippy::too_many_arguments)]
fn trace_light(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    out: &mut TileSamples,
    stop: &AtomicBool,
    vertices: &mut Vec<LightVertex>,
    paths: &mut Vec<LightPath>,
    wave: &mut Wave,
) -> Option<()> {
    let lights = &scene.lights;
    let m = cfg.mis;
    let area = scene.camera.image_plane_area() as f32;
    let weighted = !cfg.light_only;
    paths.clear();
    wave.clear();
    let Wave {
        rays,
        next_rays,
        hits,
        alive,
        shadow,
        pending,
        blocked,
        ..
    } = wave;
    // Emission.
    for (slot, &(pixel, sample, _, _)) in coords.iter().enumerate() {
        let mut rng = Rng::stream(seed ^ LIGHT_STREAM, pixel, sample);
        let j = lights.choose(rng.f32());
        let l = &lights.list[j];
        let ns = uniform_sphere([rng.f32(), rng.f32()]);
        let y0 = (l.centre + ns.as_dvec3() * l.radius).as_vec3();
        let inward = rng.f32() < 0.5 && !lights.outward_only[j];
        let face = if inward { -ns } else { ns };
        let dir = to_world(cosine_hemisphere([rng.f32(), rng.f32()]), face);
        let cos_y0 = dir.dot(face);
        let area_pdf = lights.area_pdf[j];
        let emission_pdf_w = lights.emission_pdf(j, cos_y0);
        if !(cos_y0 > 0.0 && emission_pdf_w > 0.0) {
            continue;
        }
        let err_y0 = scene.light_point_err(j, y0);
        // Strategy (1, 1): the light point itself, seen by the camera.
        if cfg.max_depth >= 1
            && let Some(c) = see(scene, y0, ns, err_y0)
        {
            let cos_y = c.to_eye.dot(ns).abs();
            let w = if weighted {
                mis::weight_light_point_to_camera(
                    m,
                    camera_pdf_w(area, c.cos_cam),
                    cos_y,
                    c.dist2,
                    area_pdf,
                )
            } else {
                1.0
            };
            let value = l.emission * (cos_y / (c.dist2 * area * c.cos_cam.powi(3) * area_pdf) * w);
            if value.max_element() > 0.0 {
                shadow.push(c.ray);
                pending.push(Pending {
                    target: c.pixel,
                    splat: true,
                    value,
                    weight: w,
                    strategy: strategy_index(1, 1) as u32,
                });
            }
        }
        if cfg.max_depth < 2 {
            continue;
        }
        rays.push(spawn(y0, ns, err_y0, dir));
        let beta = l.emission * (cos_y0 / emission_pdf_w);
        paths.push(LightPath {
            slot: slot as u32,
            rng,
            beta,
            rr_scale: 1.0 / beta.max_element(),
            depth: 0,
            mis: SubpathMis::default(),
            light: j,
            y0,
            cos_y0,
            emission_pdf_w,
        });
    }
    out.rays.light += rays.len() as u64;
    resolve(tracer, shadow, pending, blocked, out, cfg.record_strategies);
    while !paths.is_empty() {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        hits.clear();
        hits.resize(rays.len(), Hit::none(0.0));
        tracer.intersect(rays, hits);
        shadow.clear();
        pending.clear();
        alive.clear();
        next_rays.clear();
        let wave_start = vertices.len();
        for (i, p) in paths.iter_mut().enumerate() {
            let next = light_step(scene, cfg, p, rays, hits[i], i, vertices);
            alive.push(next.is_some());
            if let Some(r) = next {
                next_rays.push(r);
            }
        }
        splat_to_camera(scene, cfg, area, &vertices[wave_start..], shadow, pending);
        if cfg.light_only {
            vertices.clear(); // light tracing joins nothing to them
        }
        retain_flagged(paths, alive);
        resolve(tracer, shadow, pending, blocked, out, cfg.record_strategies);
        std::mem::swap(rays, next_rays);
        out.rays.light += rays.len() as u64;
    }
    Some(())
}

/// Strategies (depth + 1, 1): a wave's new light vertices seen by the camera, queued for
/// their shadow rays in order. Taken after the wave's vertices, in one loop, whose
/// iterations (each a chain of f64 divisions and roots in [`see`]) overlap.
fn splat_to_camera(
    scene: &Scene,
    cfg: &BdptConfig,
    area: f32,
    vertices: &[LightVertex],
    shadow: &mut RayBatch,
    pending: &mut Vec<Pending>,
) {
    for y in vertices {
        if y.depth >= cfg.max_depth {
            continue;
        }
        let Some(c) = see(scene, y.x, y.n, y.err) else {
            continue;
        };
        let mat = scene.material_of(y.prim);
        let Some((f, _, rev)) = mat.eval_pdfs(y.wi, c.to_eye, y.n, cfg.sampling) else {
            continue;
        };
        let cos_y = c.to_eye.dot(y.n).abs();
        let w = if cfg.light_only {
            1.0
        } else {
            mis::weight_to_camera(
                cfg.mis,
                &y.mis,
                camera_pdf_w(area, c.cos_cam),
                cos_y,
                c.dist2,
                rev,
            )
        };
        let value = y.beta * f * (cos_y / (c.dist2 * area * c.cos_cam.powi(3)) * w);
        if value.max_element() > 0.0 {
            shadow.push(c.ray);
            pending.push(Pending {
                target: c.pixel,
                splat: true,
                value,
                weight: w,
                strategy: strategy_index(y.depth + 1, 1) as u32,
            });
        }
    }
}

/// One vertex of a light subpath: store it (for joins and the camera splat), scatter.
#[inline]
fn light_step(
    scene: &Scene,
    cfg: &BdptConfig,
    p: &mut LightPath,
    rays: &RayBatch,
    hit: Hit,
    i: usize,
    vertices: &mut Vec<LightVertex>,
) -> Option<Ray> {
    if !hit.is_hit() {
        return None;
    }
    let m = cfg.mis;
    let ray = rays.get(i);
    let s = scene.surface(hit.prim, ray.origin, ray.dir, hit.t);
    let wi = -ray.dir;
    let cos_in = wi.dot(s.n).abs();
    if !(cos_in > 0.0) {
        return None;
    }
    // The MIS state is read only by BDPT's weights (light tracing weighs every splat 1).
    // It is updated in a local and stored from there: copying it back out of the path right
    // after its two halves were written stalled on store forwarding.
    let mut mis = p.mis;
    if !cfg.light_only {
        if p.depth == 0 {
            let nee = if s.light == Some(p.light) {
                0.0
            } else {
                scene.lights.pdf(p.light, s.x, p.y0)
            };
            mis = SubpathMis::light_first_hit(m, nee, p.emission_pdf_w, p.cos_y0, cos_in);
        } else {
            mis.hit(m, hit.t * hit.t, cos_in);
        }
    }
    p.mis = mis;
    p.depth += 1;
    let mat = scene.material_of(hit.prim);
    if !mat.is_delta() {
        vertices.push(LightVertex {
            slot: p.slot,
            x: s.x,
            n: s.n,
            err: s.err,
            wi,
            beta: p.beta,
            prim: hit.prim,
            mis,
            depth: p.depth,
        });
    }
    // A further vertex is useful only if it can still be part of a path of <= max_depth.
    if p.depth + 2 > cfg.max_depth {
        return None;
    }
    scatter(
        mat,
        wi,
        s.n,
        &mut p.rng,
        cfg,
        Transport::Importance,
        &mut p.beta,
        p.rr_scale,
        &mut p.mis,
        p.depth,
    )
    .map(|d| spawn(s.x, s.n, s.err, d))
}

/// Samples the next direction at a vertex, updating throughput and MIS quantities, with
/// Russian roulette from `rr_start` segments on the throughput `beta` times `rr_scale`
/// (1 for camera subpaths, whose throughput starts at 1; the inverse of the emitted
/// throughput for light subpaths, which otherwise carry tens of units and would never be
/// cut); `None` ends the subpath.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scatter(
    mat: &Material,
    wo: Vec3,
    n: Vec3,
    rng: &mut Rng,
    cfg: &BdptConfig,
    transport: Transport,
    beta: &mut Vec3,
    rr_scale: f32,
    state: &mut SubpathMis,
    depth: u32,
) -> Option<Vec3> {
    let bs = mat.sample(wo, n, rng, cfg.sampling, transport)?;
    let cos_out = bs.wi.dot(n).abs();
    if !(cos_out > 0.0) {
        return None;
    }
    if !cfg.light_only {
        state.scatter(cfg.mis, cos_out, bs.pdf, bs.rev_pdf, bs.delta);
    }
    *beta *= bs.weight;
    if depth >= cfg.rr_start {
        let q = (beta.max_element() * rr_scale).min(0.95);
        if !(rng.f32() < q) {
            return None;
        }
        *beta /= q;
    }
    if !(beta.max_element() > 0.0) {
        return None;
    }
    Some(bs.wi)
}

/// Phase two: every slot's camera subpath, joined to its light subpath.
#[allow(clippy::too_many_arguments)]
fn trace_camera(
    scene: &Scene,
    tracer: &dyn Tracer,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    vertices: &[LightVertex],
    starts: &[u32],
    out: &mut TileSamples,
    stop: &AtomicBool,
    paths: &mut Vec<CameraPath>,
    wave: &mut Wave,
) -> Option<()> {
    let cam = &scene.camera;
    let area = cam.image_plane_area() as f32;
    let forward = cam.forward.as_vec3();
    let near = cam.near as f32;
    paths.clear();
    wave.clear();
    let Wave {
        rays,
        next_rays,
        hits,
        alive,
        shadow,
        pending,
        blocked,
        nee_requests,
        nee_samples,
        nee_sampled,
        nee,
    } = wave;
    let lanes = tracer.shade_in_lanes();
    for (slot, &(pixel, sample, x, y)) in coords.iter().enumerate() {
        let mut rng = Rng::stream(seed, pixel, sample);
        let (o, d) = cam.ray(x as f32 + rng.f32(), y as f32 + rng.f32());
        let cos = d.dot(forward);
        rays.push(Ray::new(o, d, 0.0, f32::INFINITY));
        paths.push(CameraPath {
            slot: slot as u32,
            rng,
            beta: Vec3::ONE,
            depth: 0,
            mis: SubpathMis::camera(cfg.mis, camera_pdf_w(area, cos)),
            prev_x: o,
            prev_light: None,
            near_offset: near / cos,
        });
    }
    out.rays.camera += rays.len() as u64;
    let mut first_wave = true;
    while !paths.is_empty() {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        if !first_wave {
            out.rays.bounce += rays.len() as u64;
        }
        first_wave = false;
        hits.clear();
        hits.resize(rays.len(), Hit::none(0.0));
        tracer.intersect(rays, hits);
        nee_draws(
            scene,
            cfg,
            paths,
            rays,
            hits,
            lanes,
            nee_requests,
            nee_samples,
            nee_sampled,
            nee,
        );
        shadow.clear();
        pending.clear();
        alive.clear();
        next_rays.clear();
        for (i, p) in paths.iter_mut().enumerate() {
            let lv =
                &vertices[starts[p.slot as usize] as usize..starts[p.slot as usize + 1] as usize];
            let draw = (nee[i] != NO_DRAW).then(|| {
                let k = nee[i] as usize;
                NeeDraw {
                    light: nee_requests[k].light,
                    sample: nee_sampled[k].then(|| &nee_samples[k]),
                }
            });
            let next = camera_step(
                scene,
                cfg,
                p,
                rays,
                hits[i],
                i,
                draw,
                lv,
                &mut out.values,
                &mut out.records,
                shadow,
                pending,
            );
            alive.push(next.is_some());
            if let Some(r) = next {
                next_rays.push(r);
            }
        }
        retain_flagged(paths, alive);
        resolve(tracer, shadow, pending, blocked, out, cfg.record_strategies);
        std::mem::swap(rays, next_rays);
    }
    Some(())
}

/// The next-event draws of a camera wave, before its vertices are shaded: `nee[i]` for every
/// vertex that can reach next-event estimation (a hit on a non-delta surface short of the
/// last segment; a superset of those [`camera_step`] estimates from). The light and the two
/// sample numbers are the first draws of a vertex's stream, so taking them here keeps every
/// stream's order; the samples are taken eight at a time in SIMD lanes if `lanes`
/// ([`crate::light::Lights::sample8`], bit-identical to one at a time).
#[allow(clippy::too_many_arguments)]
fn nee_draws(
    scene: &Scene,
    cfg: &BdptConfig,
    paths: &mut [CameraPath],
    rays: &RayBatch,
    hits: &[Hit],
    lanes: bool,
    requests: &mut Vec<NeeRequest>,
    samples: &mut Vec<LightSample>,
    sampled: &mut Vec<bool>,
    nee: &mut Vec<u32>,
) {
    let lights = &scene.lights;
    nee.clear();
    nee.resize(paths.len(), NO_DRAW);
    if lights.is_empty() {
        return;
    }
    requests.clear();
    for (i, p) in paths.iter_mut().enumerate() {
        let hit = hits[i];
        if !hit.is_hit() || p.depth + 1 >= cfg.max_depth || scene.material_of(hit.prim).is_delta() {
            continue;
        }
        let ray = rays.get(i);
        let x = scene.surface(hit.prim, ray.origin, ray.dir, hit.t).x;
        let light = lights.choose(p.rng.f32()) as u32;
        let u = [p.rng.f32(), p.rng.f32()];
        nee[i] = requests.len() as u32;
        requests.push(NeeRequest { light, x, u });
    }
    lights.sample_each(
        requests.len(),
        lanes,
        |k| (requests[k].light as usize, requests[k].x, requests[k].u),
        samples,
        sampled,
    );
}

/// One vertex of a camera subpath: emission (s = 0), next-event estimation (s = 1) with the
/// light sample drawn for it by [`nee_draws`], joins to every light vertex (s >= 2), then the
/// next direction.
#[allow(clippy::too_many_arguments)]
#[inline]
fn camera_step(
    scene: &Scene,
    cfg: &BdptConfig,
    p: &mut CameraPath,
    rays: &RayBatch,
    hit: Hit,
    i: usize,
    nee: Option<NeeDraw>,
    light_vertices: &[LightVertex],
    values: &mut [Vec3],
    records: &mut Vec<StrategyRecord>,
    shadow: &mut RayBatch,
    pending: &mut Vec<Pending>,
) -> Option<Ray> {
    let lights = &scene.lights;
    let m = cfg.mis;
    let ray = rays.get(i);
    let slot = p.slot as usize;
    if !hit.is_hit() {
        // Only camera paths can see the background.
        let v = p.beta * scene.background;
        values[slot] += v;
        if cfg.record_strategies && v != Vec3::ZERO {
            records.push(StrategyRecord {
                strategy: strategy_index(0, p.depth + 2) as u32,
                target: p.slot,
                splat: false,
                weighted: v,
                unweighted: v,
            });
        }
        return None;
    }
    let s = scene.surface(hit.prim, ray.origin, ray.dir, hit.t);
    let wo = -ray.dir;
    let cos_in = wo.dot(s.n).abs();
    if !(cos_in > 0.0) {
        return None;
    }
    let dist = if p.depth == 0 {
        hit.t + p.near_offset
    } else {
        hit.t
    };
    p.mis.hit(m, dist * dist, cos_in);
    p.depth += 1;
    let depth = p.depth; // camera vertices: t = depth + 1
    // (0, t): an emitter hit.
    if let Some(j) = s.light {
        let l = &lights.list[j];
        let area_pdf = lights.area_pdf[j];
        let direct = depth == 1;
        let nee = if direct || p.prev_light == Some(j) {
            0.0
        } else {
            lights.pdf(j, p.prev_x, s.x)
        };
        let emission_pdf_w = lights.emission_pdf(j, cos_in);
        let w = mis::weight_emitter_hit(
            m,
            &p.mis,
            direct,
            area_pdf,
            nee,
            cos_in,
            dist * dist,
            emission_pdf_w,
        );
        let v = p.beta * l.emission * w;
        values[slot] += v;
        if cfg.record_strategies {
            records.push(StrategyRecord {
                strategy: strategy_index(0, depth + 1) as u32,
                target: p.slot,
                splat: false,
                weighted: v,
                unweighted: p.beta * l.emission,
            });
        }
    }
    if depth >= cfg.max_depth {
        return None;
    }
    let mat = scene.material_of(hit.prim);
    if !mat.is_delta() {
        // (1, t): next-event estimation.
        debug_assert!(lights.is_empty() || nee.is_some(), "no next-event draw");
        if let Some(NeeDraw { light, sample }) = nee {
            let j = light as usize;
            if s.light != Some(j)
                && let Some(ls) = sample
                && let Some((f, pdf_fwd, pdf_rev)) = mat.eval_pdfs(wo, ls.wi, s.n, cfg.sampling)
            {
                let cos_light = ls.normal.dot(ls.wi).abs();
                let cos_cam = ls.wi.dot(s.n).abs();
                let w = mis::weight_nee(
                    m,
                    &p.mis,
                    ls.pdf,
                    pdf_fwd,
                    pdf_rev,
                    lights.emission_pdf(j, cos_light),
                    cos_cam,
                    cos_light,
                );
                let value = p.beta * f * ls.emission * (cos_cam * w / ls.pdf);
                let err_y = scene.light_point_err(j, ls.point);
                if value.max_element() > 0.0
                    && let Some(r) = shadow_ray(s.x, s.n, s.err, ls.point, err_y)
                {
                    shadow.push(r);
                    pending.push(Pending {
                        target: p.slot,
                        splat: false,
                        value,
                        weight: w,
                        strategy: strategy_index(1, depth + 1) as u32,
                    });
                }
            }
        }
        // (s, t), s >= 2: join to every usable light vertex (in depth order, so the
        // first one too deep ends the loop).
        for y in light_vertices {
            if y.depth + depth + 1 > cfg.max_depth {
                break;
            }
            let d = y.x - s.x;
            let dist2 = d.length_squared();
            if !(dist2 > 0.0) {
                continue;
            }
            let dir = d / dist2.sqrt();
            let Some((f_cam, cam_fwd, cam_rev)) = mat.eval_pdfs(wo, dir, s.n, cfg.sampling) else {
                continue;
            };
            let mat_y = scene.material_of(y.prim);
            let Some((f_light, light_fwd, light_rev)) =
                mat_y.eval_pdfs(y.wi, -dir, y.n, cfg.sampling)
            else {
                continue;
            };
            let (cos_cam, cos_light) = (dir.dot(s.n).abs(), dir.dot(y.n).abs());
            let w = mis::weight_connect(
                m, &p.mis, &y.mis, cam_fwd, cam_rev, light_fwd, light_rev, cos_cam, cos_light,
                dist2,
            );
            let value = p.beta * f_cam * f_light * y.beta * (cos_cam * cos_light / dist2 * w);
            if value.max_element() > 0.0
                && let Some(r) = join_ray(s.x, s.n, s.err, y.x, y.n, y.err)
            {
                shadow.push(r);
                pending.push(Pending {
                    target: p.slot,
                    splat: false,
                    value,
                    weight: w,
                    strategy: strategy_index(y.depth + 1, depth + 1) as u32,
                });
            }
        }
    }
    let dir = scatter(
        mat,
        wo,
        s.n,
        &mut p.rng,
        cfg,
        Transport::Radiance,
        &mut p.beta,
        1.0,
        &mut p.mis,
        depth,
    )?;
    p.prev_x = s.x;
    p.prev_light = s.light;
    Some(spawn(s.x, s.n, s.err, dir))
}
