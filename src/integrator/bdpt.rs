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
use neumann_kernels::wide::{bytemuck, f32x8, i32x8};
use neumann_kernels::{Appender, Hit, LANES, Ray, Ray8, RayBatch};

use super::emit::{self, Draws8, EmitLight};
use super::join::{self, CameraEnd, End, HALF, Joined, LightBlock, Prepared};
use super::mis::{self, MisMode, SubpathMis};
use super::{
    Splat, StrategyRecord, Tile, TileSamples, occlude_wave, retain_flagged, shadow_ray, spawn,
    strategy_index,
};
use crate::light::LightSample;
use crate::material::{Material, Sampling, Transport};
use crate::num::positive;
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

impl LightVertex {
    #[inline(always)]
    fn end<'a>(&self, scene: &'a Scene) -> End<'a> {
        End {
            mat: scene.material_of(self.prim),
            x: self.x,
            n: self.n,
            w: self.wi,
            err: self.err,
            beta: self.beta,
            mis: self.mis,
        }
    }
}

/// A camera vertex waiting for its joins in lanes ([`join_wave`]).
#[derive(Clone, Copy, Debug)]
struct CameraJoin {
    end: CameraEnd,
    slot: u32,
    /// Segments from the eye.
    depth: u32,
    /// The first of its slot's light vertices, in [`Scratch::vertices`] and in
    /// [`Scratch::blocks`], and how many of them it can join.
    first: u32,
    block: u32,
    count: u32,
    /// With `end`, for the joins [`join::join`] takes.
    wo: Vec3,
    mis: SubpathMis,
    prim: u32,
}

impl CameraJoin {
    #[inline(always)]
    fn end<'a>(&self, scene: &'a Scene) -> End<'a> {
        self.end
            .end(scene.material_of(self.prim), self.wo, self.mis)
    }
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

/// The contributions waiting for a wave's shadow rays, one per ray and in packets aligned
/// with the ray batch's (`u32` fields as `f32` bits), so that a batch of joins in lanes
/// appends its kept lanes a field at a time ([`Appender`]), as it appends their rays.
#[derive(Default)]
struct PendingBatch {
    len: usize,
    packets: Vec<PendingPack>,
}

#[derive(Clone, Copy, Debug, Default)]
struct PendingPack {
    target: f32x8,
    splat: f32x8,
    value: [f32x8; 3],
    weight: f32x8,
    strategy: f32x8,
}

impl PendingBatch {
    fn clear(&mut self) {
        self.len = 0;
        self.packets.clear();
    }

    #[inline]
    fn push(&mut self, p: Pending) {
        let (k, l) = (self.len / LANES, self.len % LANES);
        if l == 0 {
            self.packets.push(PendingPack::default());
        }
        let pack = &mut self.packets[k];
        let bits = |x: u32| f32::from_bits(x);
        let [vx, vy, vz] = &mut pack.value;
        let fields = [
            (&mut pack.target, bits(p.target)),
            (&mut pack.splat, bits(p.splat as u32)),
            (vx, p.value.x),
            (vy, p.value.y),
            (vz, p.value.z),
            (&mut pack.weight, p.weight),
            (&mut pack.strategy, bits(p.strategy)),
        ];
        for (f, x) in fields {
            f.as_mut_array()[l] = x;
        }
        self.len += 1;
    }

    /// Appends the lanes set in `keep`, as [`RayBatch::push_lanes`] appends rays: `target`,
    /// `value`, `weight`, `strategy` lane by lane, all splats or all camera contributions.
    #[inline]
    fn push_lanes(
        &mut self,
        target: f32x8,
        splat: bool,
        value: [f32x8; 3],
        weight: f32x8,
        strategy: f32x8,
        keep: u32,
    ) {
        if keep & ((1 << LANES) - 1) == 0 {
            return;
        }
        let (k, a) = Appender::new(&mut self.len, keep);
        if self.packets.len() == k {
            self.packets.push(PendingPack::default());
        }
        let cur = &mut self.packets[k];
        let mut next = PendingPack::default(); // pushed whole, as in `RayBatch::push_lanes`
        a.append(&mut cur.target, &mut next.target, target);
        let splat = f32x8::splat(f32::from_bits(splat as u32));
        a.append(&mut cur.splat, &mut next.splat, splat);
        for ((c, n), v) in cur.value.iter_mut().zip(&mut next.value).zip(value) {
            a.append(c, n, v);
        }
        a.append(&mut cur.weight, &mut next.weight, weight);
        a.append(&mut cur.strategy, &mut next.strategy, strategy);
        self.packets.push(next);
        self.packets.truncate(self.len.div_ceil(LANES));
    }

    /// Contribution `i` (the lane tests read the batch back with it).
    #[cfg(test)]
    fn get(&self, i: usize) -> Pending {
        assert!(i < self.len, "pending {i} of {}", self.len);
        let (pack, l) = (&self.packets[i / LANES], i % LANES);
        let at = |v: &f32x8| v.as_array()[l];
        Pending {
            target: at(&pack.target).to_bits(),
            splat: at(&pack.splat).to_bits() != 0,
            value: Vec3::new(at(&pack.value[0]), at(&pack.value[1]), at(&pack.value[2])),
            weight: at(&pack.weight),
            strategy: at(&pack.strategy).to_bits(),
        }
    }
}

/// The buffers of one tile's waves, kept by each worker thread from tile to tile (as pbrt
/// keeps per-thread scratch buffers), so that no tile pays page faults and reallocation
/// copies for them.
#[derive(Default)]
struct Scratch {
    coords: Vec<(u64, u64, u32, u32)>,
    /// Light vertices as stored (wave by wave), then grouped by slot.
    stored: Vec<LightVertex>,
    vertices: Vec<LightVertex>,
    starts: Vec<u32>,
    cursor: Vec<u32>,
    /// Packet backend: each slot's light vertices four at a time for the lane joins, and
    /// where each slot's blocks start.
    blocks: Vec<LightBlock>,
    block_starts: Vec<u32>,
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
    pending: PendingBatch,
    blocked: Vec<bool>,
    /// Camera waves, packet backend: the vertices to join in lanes after the wave is shaded.
    joins: Vec<CameraJoin>,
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
    let cam = scene.camera();
    let v = x.as_dvec3() - cam.eye;
    let (px, py, depth) = cam.project(v)?;
    if depth <= cam.near {
        return None; // in front of the near plane
    }
    let d2 = v.length_squared();
    let d = d2.sqrt();
    let inv_d = 1.0 / d;
    let to_eye = (-v * inv_d).as_vec3();
    // The ray runs from x, pushed off its surface toward the eye, aimed at the eye from
    // there (aimed from x, it would pass the eye by up to the offset, and cross a surface
    // through the eye before reaching it), and stops at the near plane, where camera rays
    // start: geometry between the near plane and the eye is invisible to the camera. It
    // ends the origin's offset bound short of that.
    let side = if to_eye.dot(n) >= 0.0 { err } else { -err };
    let o = x + n * side;
    let to_o = cam.eye - o.as_dvec3();
    let dist_o = to_o.length();
    let depth_o = -to_o.dot(cam.forward);
    let tmax = (dist_o - cam.near * dist_o / depth_o) as f32 - err;
    if !positive(tmax) {
        return None;
    }
    let (w, h) = (cam.width, cam.height);
    let pixel = (py as u32).min(h - 1) * w + (px as u32).min(w - 1);
    Some(CameraHit {
        pixel,
        ray: Ray::new(o, (to_o / dist_o).as_vec3(), 0.0, tmax),
        dist2: d2 as f32,
        cos_cam: (depth * inv_d) as f32,
        to_eye,
    })
}

/// Renders samples `first .. first + n` of every pixel of `tile` by light tracing or BDPT
/// into `out` (reset first). `None` if `stop` was raised.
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
    out: &mut TileSamples,
) -> Option<()> {
    let width = scene.camera().width;
    let slots = (tile.w * tile.h * n) as usize;
    out.reset(tile, first, n);
    out.light_paths = slots as u64;
    if scene.lights().is_empty() && cfg.light_only {
        return Some(());
    }
    let Scratch {
        coords,
        stored,
        vertices,
        starts,
        cursor,
        blocks,
        block_starts,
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
    if !scene.lights().is_empty() {
        trace_light(
            scene,
            tracer,
            cfg,
            coords,
            seed,
            out,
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
        // Every element is overwritten below (the sort is a permutation), so only the
        // length matters: elements kept from the previous tile are not copied again.
        vertices.truncate(stored.len());
        let kept = vertices.len();
        vertices.extend_from_slice(&stored[kept..]);
        cursor.clear();
        cursor.extend_from_slice(&starts[..slots]);
        for v in stored.iter() {
            let k = &mut cursor[v.slot as usize];
            vertices[*k as usize] = *v;
            *k += 1;
        }
        // The packet backend's lane joins read each slot's vertices four at a time.
        blocks.clear();
        block_starts.clear();
        if tracer.shade_in_lanes() {
            for s in 0..slots {
                block_starts.push(blocks.len() as u32);
                let slot = &vertices[starts[s] as usize..starts[s + 1] as usize];
                for chunk in slot.chunks(HALF) {
                    blocks.push(LightBlock::default());
                    let b = blocks.last_mut().expect("pushed above");
                    for (l, y) in chunk.iter().enumerate() {
                        b.set(l, cfg.mis, cfg.sampling, &y.end(scene), y.depth as i32);
                    }
                }
            }
        }
        trace_camera(
            scene,
            tracer,
            cfg,
            coords,
            seed,
            vertices,
            starts,
            blocks,
            block_starts,
            out,
            stop,
            camera_paths,
            wave,
        )?;
    }
    Some(())
}

/// Traces the shadow rays of a wave and adds the unblocked contributions.
fn resolve(
    tracer: &dyn Tracer,
    rays: &RayBatch,
    pending: &PendingBatch,
    blocked: &mut Vec<bool>,
    out: &mut TileSamples,
    record: bool,
) {
    if rays.is_empty() {
        return;
    }
    occlude_wave(tracer, rays, blocked, &mut out.rays);
    // A packet at a time, its fields read as arrays, in the order the contributions were
    // queued.
    assert_eq!(blocked.len(), pending.len);
    let bits = |v: f32x8| bytemuck::cast::<f32x8, [u32; LANES]>(v);
    for (pack, blocked) in pending.packets.iter().zip(blocked.chunks(LANES)) {
        let (target, splat) = (bits(pack.target), bits(pack.splat));
        let [vx, vy, vz] = pack.value.map(|v| v.to_array());
        for (l, &b) in blocked.iter().enumerate() {
            if b {
                continue;
            }
            let value = Vec3::new(vx[l], vy[l], vz[l]);
            if splat[l] != 0 {
                out.splats.push(Splat {
                    pixel: target[l],
                    value,
                });
            } else {
                out.values[target[l] as usize] += value;
            }
            if record {
                let weight = pack.weight.as_array()[l];
                out.records.push(StrategyRecord {
                    strategy: bits(pack.strategy)[l],
                    target: target[l],
                    splat: splat[l] != 0,
                    weighted: value,
                    unweighted: if weight > 0.0 {
                        value / weight
                    } else {
                        Vec3::ZERO
                    },
                });
            }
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
    let lanes = tracer.shade_in_lanes();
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
    // Emission: on the packet backend eight starts at a time in lanes, bit for bit the
    // same as one at a time.
    if lanes {
        emit_in_lanes(scene, cfg, coords, seed, paths, rays, shadow, pending);
    } else {
        emit_one_at_a_time(scene, cfg, coords, seed, paths, rays, shadow, pending);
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
        splat_to_camera(scene, cfg, lanes, &vertices[wave_start..], shadow, pending);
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

/// The starts of the light subpaths of `coords`, one at a time: a uniform point on the
/// chosen light, a cosine-distributed direction from the chosen face, the point seen by the
/// camera (strategy (1, 1), queued for its shadow ray) and the first ray with its path.
#[allow(clippy::too_many_arguments)]
fn emit_one_at_a_time(
    scene: &Scene,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    paths: &mut Vec<LightPath>,
    rays: &mut RayBatch,
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
) {
    let lights = scene.lights();
    let m = cfg.mis;
    let area = scene.camera().image_plane_area() as f32;
    let weighted = !cfg.light_only;
    for (slot, &(pixel, sample, _, _)) in coords.iter().enumerate() {
        let mut rng = Rng::stream(seed ^ LIGHT_STREAM, pixel, sample);
        let j = lights.choose(rng.f32());
        let l = &lights.get(j);
        let ns = uniform_sphere([rng.f32(), rng.f32()]);
        let y0 = (l.centre + ns.as_dvec3() * l.radius).as_vec3();
        let inward = rng.f32() < 0.5 && !lights.get(j).outward_only;
        let face = if inward { -ns } else { ns };
        let dir = to_world(cosine_hemisphere([rng.f32(), rng.f32()]), face);
        let cos_y0 = dir.dot(face);
        let area_pdf = lights.get(j).area_pdf;
        let emission_pdf_w = lights.get(j).emission_pdf(cos_y0);
        if !(cos_y0 > 0.0 && emission_pdf_w > 0.0) {
            continue;
        }
        let err_y0 = scene.lights().point_err(j, y0);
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
}

/// The starts of the light subpaths of `coords`, eight at a time in SIMD lanes
/// ([`emit::emit8`]): what [`emit_one_at_a_time`] does, bit for bit and in the same order
/// (the random numbers drawn from each sample's stream as there).
#[allow(clippy::too_many_arguments)]
fn emit_in_lanes(
    scene: &Scene,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    paths: &mut Vec<LightPath>,
    rays: &mut RayBatch,
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
) {
    let lights = scene.lights();
    let all = EmitLight::all(scene);
    let eye = join::Eye::of(scene.camera());
    let strategy = f32x8::splat(f32::from_bits(strategy_index(1, 1) as u32));
    for (c, chunk) in coords.chunks(LANES).enumerate() {
        let mut d = Draws8::default();
        let mut rngs: [Option<Rng>; LANES] = Default::default();
        for (l, &(pixel, sample, _, _)) in chunk.iter().enumerate() {
            // Drawn from in its place: a stream built in a local and then moved would be
            // stored a word at a time and reloaded whole (a store-forwarding stall).
            let rng = rngs[l].insert(Rng::stream(seed ^ LIGHT_STREAM, pixel, sample));
            let j = lights.choose(rng.f32());
            d.light[l] = j;
            d.point[l] = [rng.f32(), rng.f32()];
            if rng.f32() < 0.5 && !lights.get(j).outward_only {
                d.inward |= 1 << l;
            }
            d.dir[l] = [rng.f32(), rng.f32()];
        }
        // Lanes past the end start from the first lane's light (and are dropped).
        for l in chunk.len()..LANES {
            d.light[l] = d.light[0];
        }
        let e = emit::emit8(cfg.mis, !cfg.light_only, &eye, &all, &d);
        let valid = e.valid & ((1 << chunk.len()) - 1);
        if cfg.max_depth >= 1 {
            let sp = &e.splat;
            let keep = sp.bits & valid;
            let target = bytemuck::cast::<[u32; LANES], f32x8>(sp.pixel);
            shadow.push_lanes(&sp.rays, keep);
            pending.push_lanes(target, true, sp.value, sp.weight, strategy, keep);
        }
        if cfg.max_depth < 2 {
            continue;
        }
        rays.push_lanes(&e.rays, valid);
        let (y0, beta) = (e.y0.map(|v| v.to_array()), e.beta.map(|v| v.to_array()));
        let (cos_y0, pdf_w, rr) = (
            e.cos_y0.to_array(),
            e.emission_pdf_w.to_array(),
            e.rr_scale.to_array(),
        );
        let mut live = valid;
        while live != 0 {
            let l = live.trailing_zeros() as usize;
            live &= live - 1;
            paths.push(LightPath {
                slot: (c * LANES + l) as u32,
                rng: rngs[l].take().expect("drawn above"),
                beta: Vec3::new(beta[0][l], beta[1][l], beta[2][l]),
                rr_scale: rr[l],
                depth: 0,
                mis: SubpathMis::default(),
                light: d.light[l],
                y0: Vec3::new(y0[0][l], y0[1][l], y0[2][l]),
                cos_y0: cos_y0[l],
                emission_pdf_w: pdf_w[l],
            });
        }
    }
}

/// Strategies (depth + 1, 1): a wave's new light vertices seen by the camera, queued for
/// their shadow rays in order. Taken after the wave's vertices, in one loop, whose
/// iterations (each a chain of f64 divisions and roots in [`see`]) overlap; on the packet
/// backend eight at a time in SIMD lanes ([`join::splat8`], bit for bit the same).
fn splat_to_camera(
    scene: &Scene,
    cfg: &BdptConfig,
    lanes: bool,
    vertices: &[LightVertex],
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
) {
    let cam = scene.camera();
    let area = cam.image_plane_area() as f32;
    if !lanes {
        for y in vertices {
            if let Some((r, p)) = splat_one(scene, cfg, area, y) {
                shadow.push(r);
                pending.push(p);
            }
        }
        return;
    }
    let eye = join::Eye::of(cam);
    for chunk in vertices.chunks(LANES) {
        let mut blocks = [LightBlock::default(); 2];
        let mut usable = 0u32;
        for (l, y) in chunk.iter().enumerate() {
            if y.depth < cfg.max_depth {
                let b = &mut blocks[l / HALF];
                b.set(
                    l % HALF,
                    cfg.mis,
                    cfg.sampling,
                    &y.end(scene),
                    y.depth as i32,
                );
                usable |= 1 << l;
            }
        }
        let [ya, yb] = &blocks;
        let j = join::splat8(cfg.mis, !cfg.light_only, &eye, ya, yb);
        let keep = j.bits & (ya.lanes as u32 | (yb.lanes as u32) << HALF) & usable;
        let mut scalar = (ya.scalar as u32 | (yb.scalar as u32) << HALF) & usable;
        // strategy_index(s, 1) = (s - 1)(s + 2)/2 + s.
        let s_ = join::cat_i32(&ya.depth, &yb.depth) + i32x8::splat(1);
        let strategy = ((s_ - i32x8::splat(1)) * (s_ + i32x8::splat(2))) >> 1;
        let strategy = bytemuck::cast::<i32x8, f32x8>(strategy + s_);
        let target = bytemuck::cast::<[u32; LANES], f32x8>(j.pixel);
        let push = |shadow: &mut RayBatch, pending: &mut PendingBatch, mask: u32| {
            shadow.push_lanes(&j.rays, mask);
            pending.push_lanes(target, true, j.value, j.weight, strategy, mask);
        };
        let mut from = 0u32; // lanes below are queued
        while scalar != 0 {
            let l = scalar.trailing_zeros();
            scalar &= scalar - 1;
            push(shadow, pending, keep & !(!0 << l) & (!0 << from));
            if let Some((r, p)) = splat_one(scene, cfg, area, &chunk[l as usize]) {
                shadow.push(r);
                pending.push(p);
            }
            from = l + 1;
        }
        push(shadow, pending, keep & (!0 << from));
    }
}

/// Light vertex `y` seen by the camera (strategy (depth + 1, 1)): its shadow ray toward the
/// eye and what it adds to the pixel it projects to.
#[inline(always)]
fn splat_one(
    scene: &Scene,
    cfg: &BdptConfig,
    area: f32,
    y: &LightVertex,
) -> Option<(Ray, Pending)> {
    if y.depth >= cfg.max_depth {
        return None;
    }
    let c = see(scene, y.x, y.n, y.err)?;
    let mat = scene.material_of(y.prim);
    let (f, _, rev) = mat.eval_pdfs(y.wi, c.to_eye, y.n, cfg.sampling)?;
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
    (value.max_element() > 0.0).then_some((
        c.ray,
        Pending {
            target: c.pixel,
            splat: true,
            value,
            weight: w,
            strategy: strategy_index(y.depth + 1, 1) as u32,
        },
    ))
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
    if !positive(cos_in) {
        return None;
    }
    // The MIS state is read only by BDPT's weights (light tracing weighs every splat 1).
    // It is updated in a local and stored from there: read back out of the path right after
    // its two halves are written, it would stall on store forwarding.
    let mut mis = p.mis;
    if !cfg.light_only {
        if p.depth == 0 {
            let nee = if s.light == Some(p.light) {
                0.0
            } else {
                scene.lights().pdf(p.light, s.x, p.y0)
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
    if !positive(cos_out) {
        return None;
    }
    if !cfg.light_only {
        state.scatter(cfg.mis, cos_out, bs.pdf, bs.rev_pdf, bs.delta);
    }
    *beta *= bs.weight;
    if depth >= cfg.rr_start {
        let q = (beta.max_element() * rr_scale).min(0.95);
        if rng.f32() >= q {
            return None;
        }
        *beta /= q;
    }
    if !positive(beta.max_element()) {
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
    blocks: &[LightBlock],
    block_starts: &[u32],
    out: &mut TileSamples,
    stop: &AtomicBool,
    paths: &mut Vec<CameraPath>,
    wave: &mut Wave,
) -> Option<()> {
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
        joins,
        nee_requests,
        nee_samples,
        nee_sampled,
        nee,
    } = wave;
    let lanes = tracer.shade_in_lanes();
    if lanes {
        camera_starts_in_lanes(scene, cfg, coords, seed, paths, rays);
    } else {
        camera_starts_one_at_a_time(scene, cfg, coords, seed, paths, rays);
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
            let first = starts[p.slot as usize];
            let lv = &vertices[first as usize..starts[p.slot as usize + 1] as usize];
            let join_to = JoinTo {
                vertices: lv,
                first,
                block: block_starts.get(p.slot as usize).copied(),
            };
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
                join_to,
                joins,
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
        join_wave(scene, cfg, joins, vertices, blocks, shadow, pending);
        retain_flagged(paths, alive);
        resolve(tracer, shadow, pending, blocked, out, cfg.record_strategies);
        std::mem::swap(rays, next_rays);
    }
    Some(())
}

/// The camera subpaths of `coords` and their primary rays, one at a time: a uniform point
/// in the pixel, its ray from the near plane, the camera density and the near plane's
/// distance along the ray.
fn camera_starts_one_at_a_time(
    scene: &Scene,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    paths: &mut Vec<CameraPath>,
    rays: &mut RayBatch,
) {
    let cam = scene.camera();
    let area = cam.image_plane_area() as f32;
    let forward = cam.forward.as_vec3();
    let near = cam.near as f32;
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
}

/// [`camera_starts_one_at_a_time`] eight at a time in SIMD lanes, bit for bit, with the
/// same draws from each sample's stream.
fn camera_starts_in_lanes(
    scene: &Scene,
    cfg: &BdptConfig,
    coords: &[(u64, u64, u32, u32)],
    seed: u64,
    paths: &mut Vec<CameraPath>,
    rays: &mut RayBatch,
) {
    let cam = scene.camera();
    let area = cam.image_plane_area() as f32;
    let (eye, base, dx, dy, near) = cam.f32_frame();
    let sp = |v: Vec3| [f32x8::splat(v.x), f32x8::splat(v.y), f32x8::splat(v.z)];
    let (eye, base, dx, dy, forward) =
        (sp(eye), sp(base), sp(dx), sp(dy), sp(cam.forward.as_vec3()));
    for (c, chunk) in coords.chunks(LANES).enumerate() {
        let mut rngs: [Option<Rng>; LANES] = Default::default();
        let (mut px, mut py) = ([0.0f32; LANES], [0.0f32; LANES]);
        for (l, &(pixel, sample, x, y)) in chunk.iter().enumerate() {
            let rng = rngs[l].insert(Rng::stream(seed, pixel, sample)); // in place, as above
            px[l] = x as f32 + rng.f32();
            py[l] = y as f32 + rng.f32();
        }
        let (px, py) = (f32x8::new(px), f32x8::new(py));
        // Camera::ray: d = base + dx x + dy y, origin = eye + d near, d normalised.
        let d: [f32x8; 3] = std::array::from_fn(|k| base[k] + dx[k] * px + dy[k] * py);
        let o: [f32x8; 3] = std::array::from_fn(|k| eye[k] + d[k] * f32x8::splat(near));
        let inv_len = f32x8::ONE / join::dot8(d, d).sqrt();
        let d = d.map(|v| v * inv_len);
        let cos = join::dot8(d, forward);
        // camera_pdf_w(area, cos) and the near plane's distance along the ray.
        let pdf = f32x8::ONE / (f32x8::splat(area) * cos * cos * cos);
        let near_offset = f32x8::splat(near) / cos;
        let keep = (1u32 << chunk.len()) - 1;
        let inf = f32x8::splat(f32::INFINITY);
        rays.push_lanes(&Ray8::unmasked(o, d, f32x8::ZERO, inf), keep);
        let (o, pdf, near_offset) = (
            o.map(|v| v.to_array()),
            pdf.to_array(),
            near_offset.to_array(),
        );
        for (l, rng) in rngs.iter_mut().take(chunk.len()).enumerate() {
            paths.push(CameraPath {
                slot: (c * LANES + l) as u32,
                rng: rng.take().expect("drawn above"),
                beta: Vec3::ONE,
                depth: 0,
                mis: SubpathMis::camera(cfg.mis, pdf[l]),
                prev_x: Vec3::new(o[0][l], o[1][l], o[2][l]),
                prev_light: None,
                near_offset: near_offset[l],
            });
        }
    }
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
    let lights = scene.lights();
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

/// A camera vertex's slot's light vertices: the slice, where it starts in
/// [`Scratch::vertices`], and where its blocks start in [`Scratch::blocks`] (packet
/// backend only).
#[derive(Clone, Copy)]
struct JoinTo<'a> {
    vertices: &'a [LightVertex],
    first: u32,
    block: Option<u32>,
}

/// Queues a join of camera vertex `depth` of `slot` to light vertex `y` for its shadow ray.
#[inline(always)]
fn push_join(
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
    slot: u32,
    depth: u32,
    y: &LightVertex,
    j: Joined,
) {
    shadow.push(j.ray);
    pending.push(Pending {
        target: slot,
        splat: false,
        value: j.value,
        weight: j.weight,
        strategy: strategy_index(y.depth + 1, depth + 1) as u32,
    });
}

/// The joins of a camera wave's vertices deferred by [`camera_step`] (packet backend): each
/// one's light vertices four at a time (a run), two runs per [`join::join8`] batch, in
/// order (camera vertices in wave order, each one's light vertices in depth order), queued
/// for their shadow rays; a light vertex the lanes do not take through [`join::join`] in
/// its place. Each slot's pending contributions stay in the order the scalar backend queues
/// them, so both backends' images stay the same bit for bit.
#[inline(never)]
fn join_wave(
    scene: &Scene,
    cfg: &BdptConfig,
    joins: &mut Vec<CameraJoin>,
    vertices: &[LightVertex],
    blocks: &[LightBlock],
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
) {
    let mut out = JoinOut {
        scene,
        cfg,
        vertices,
        shadow,
        pending,
    };
    let mut held: Option<(&CameraJoin, u32)> = None;
    for c in joins.iter() {
        for k in 0..c.count.div_ceil(HALF as u32) {
            match held.take() {
                None => held = Some((c, k)),
                Some(a) => out.batch(blocks, a, Some((c, k))),
            }
        }
    }
    if let Some(a) = held {
        out.batch(blocks, a, None);
    }
    joins.clear();
}

/// Where [`join_wave`] queues its joins.
struct JoinOut<'a, 'b> {
    scene: &'a Scene,
    cfg: &'a BdptConfig,
    vertices: &'a [LightVertex],
    shadow: &'b mut RayBatch,
    pending: &'b mut PendingBatch,
}

impl JoinOut<'_, '_> {
    /// Runs `a` and `b` (camera vertex, its light vertices `4k ..`) joined in one batch.
    #[inline(always)]
    fn batch(
        &mut self,
        blocks: &[LightBlock],
        a: (&CameraJoin, u32),
        b: Option<(&CameraJoin, u32)>,
    ) {
        // The light vertices a run holds, as a lane mask.
        let valid = |(c, k): (&CameraJoin, u32)| {
            let n = (c.count - k * HALF as u32).min(HALF as u32);
            (1u32 << n) - 1
        };
        let block = |(c, k): (&CameraJoin, u32)| &blocks[(c.block + k) as usize];
        let (va, vb) = (valid(a), b.map_or(0, valid));
        let bb = b.unwrap_or(a);
        let (ya, yb) = (block(a), block(bb));
        let j8 = join::join8(self.cfg.mis, &a.0.end, ya, &bb.0.end, yb);
        // Lanes are queued a run of kept lanes at a time, without a branch on whether a
        // lane carries light (a mispredicted branch a lane cost more than the lane); a
        // light vertex the lanes do not take is joined by `join` in its place.
        let keep = j8.bits & ((ya.lanes as u32 & va) | ((yb.lanes as u32 & vb) << HALF));
        let mut scalar = (ya.scalar as u32 & va) | ((yb.scalar as u32 & vb) << HALF);
        let target =
            bytemuck::cast::<i32x8, f32x8>(join::pair_i32(a.0.slot as i32, bb.0.slot as i32));
        // strategy_index(s, t) in lanes: with len = s + t - 1, (len - 1)(len + 2)/2 + s.
        let s_ = join::cat_i32(&ya.depth, &yb.depth) + i32x8::splat(1);
        let t_ = join::pair_i32(a.0.depth as i32 + 1, bb.0.depth as i32 + 1);
        let len = s_ + t_ - i32x8::splat(1);
        let strategy = ((len - i32x8::splat(1)) * (len + i32x8::splat(2))) >> 1;
        let strategy = bytemuck::cast::<i32x8, f32x8>(strategy + s_);
        let weight = f32x8::new(j8.weight);
        let push = |out: &mut Self, mask: u32| {
            out.shadow.push_lanes(&j8.rays, mask);
            out.pending
                .push_lanes(target, false, j8.value, weight, strategy, mask);
        };
        let mut from = 0u32; // lanes below are queued
        while scalar != 0 {
            let l = scalar.trailing_zeros();
            scalar &= scalar - 1;
            push(self, keep & !(!0 << l) & (!0 << from));
            let ((c, k), h) = if (l as usize) < HALF {
                (a, 0)
            } else {
                (bb, HALF)
            };
            let y = &self.vertices[(c.first + k * HALF as u32) as usize + l as usize - h];
            if let Some(j) = join::join(
                self.cfg.mis,
                self.cfg.sampling,
                &c.end(self.scene),
                &y.end(self.scene),
            ) {
                push_join(self.shadow, self.pending, c.slot, c.depth, y, j);
            }
            from = l + 1;
        }
        push(self, keep & (!0 << from));
    }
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
    join_to: JoinTo,
    joins: &mut Vec<CameraJoin>,
    values: &mut [Vec3],
    records: &mut Vec<StrategyRecord>,
    shadow: &mut RayBatch,
    pending: &mut PendingBatch,
) -> Option<Ray> {
    let lights = scene.lights();
    let m = cfg.mis;
    let ray = rays.get(i);
    let slot = p.slot as usize;
    if !hit.is_hit() {
        // Only camera paths can see the background.
        let v = p.beta * scene.background();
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
    if !positive(cos_in) {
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
        let l = &lights.get(j);
        let area_pdf = lights.get(j).area_pdf;
        let direct = depth == 1;
        let nee = if direct || p.prev_light == Some(j) {
            0.0
        } else {
            lights.pdf(j, p.prev_x, s.x)
        };
        let emission_pdf_w = lights.get(j).emission_pdf(cos_in);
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
                    lights.get(j).emission_pdf(cos_light),
                    cos_cam,
                    cos_light,
                );
                let value = p.beta * f * ls.emission * (cos_cam * w / ls.pdf);
                let err_y = scene.lights().point_err(j, ls.point);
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
        // first one too deep ends the run), in lanes after the wave where the backend
        // shades in lanes and the BSDF allows it.
        let lv = join_to.vertices;
        let too_deep = |y: &LightVertex| y.depth + depth + 1 > cfg.max_depth;
        // Usually the deepest fits, and then all do: one vertex read instead of a scan.
        let count = match lv.last() {
            Some(y) if too_deep(y) => lv.iter().position(too_deep).unwrap_or(lv.len()),
            _ => lv.len(),
        };
        let z = End {
            mat,
            x: s.x,
            n: s.n,
            w: wo,
            err: s.err,
            beta: p.beta,
            mis: p.mis,
        };
        let prepared = match join_to.block {
            Some(_) if count > 0 => CameraEnd::prepare(m, cfg.sampling, &z),
            _ => Prepared::Scalar,
        };
        match prepared {
            Prepared::Lanes(end) => joins.push(CameraJoin {
                end,
                slot: p.slot,
                depth,
                first: join_to.first,
                block: join_to.block.unwrap_or(0),
                count: count as u32,
                wo,
                mis: p.mis,
                prim: hit.prim,
            }),
            Prepared::Nothing => {}
            Prepared::Scalar => {
                for y in &lv[..count] {
                    if let Some(j) = join::join(m, cfg.sampling, &z, &y.end(scene)) {
                        push_join(shadow, pending, p.slot, depth, y, j);
                    }
                }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::uniform_sphere;

    /// Every lane of [`join::splat8`] whose vertex the lanes take equals the scalar splat
    /// of [`splat_to_camera`] ([`see`], the BSDF, the MIS weight, the shadow ray, the pixel)
    /// bit for bit, with and without MIS; lanes left to the scalar splat are exactly the
    /// glossy vertices. Random vertices on every primitive of cornell.toml (diffuse, black,
    /// glossy), most in view and facing the eye, some behind it, off the image or too deep.
    #[test]
    fn eight_lane_splats_match_scalar_bit_for_bit() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell.toml");
        // With a near plane, so that shadow rays toward the eye stop short of it.
        let src = std::fs::read_to_string(path)
            .expect("cornell.toml")
            .replace("fov = 38.0", "fov = 38.0\nnear = 0.5");
        let scene = Scene::parse(&src, "cornell.toml")
            .expect("cornell.toml parses")
            .with_size(64, 48);
        let cam = scene.camera();
        let area = cam.image_plane_area() as f32;
        let eye = join::Eye::of(cam);
        // Light subpaths store no vertex on a mirror.
        let prims: Vec<u32> = (0..(scene.geometry().spheres().len()
            + scene.geometry().planes().len()) as u32)
            .filter(|&id| !scene.material_of(id).is_delta())
            .collect();
        let mut rng = Rng::stream(9, 8, 7);
        let (mut lanes, mut kept, mut scalar, mut glossy_seen) = (0, 0, 0, 0);
        for round in 0..4000 {
            let cfg = BdptConfig {
                max_depth: 6,
                light_only: round % 5 == 4,
                mis: [MisMode::Power, MisMode::Balance, MisMode::Uniform][round % 3],
                ..BdptConfig::default()
            };
            let vertices: Vec<LightVertex> = (0..LANES)
                .map(|_| {
                    let eye = cam.eye.as_vec3();
                    // Mostly in the box in front of the eye; now and then near it, on
                    // either side of the near plane or behind the eye.
                    let x = if rng.f32() < 0.9 {
                        Vec3::new(
                            rng.f32() * 2.0 - 1.0,
                            rng.f32() * 2.0,
                            rng.f32() * 2.0 - 1.0,
                        )
                    } else {
                        eye + Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() * 2.0 - 1.5)
                    };
                    let n = uniform_sphere([rng.f32(), rng.f32()]);
                    let mut wi = uniform_sphere([rng.f32(), rng.f32()]);
                    if rng.f32() < 0.8 && (wi.dot(n) < 0.0) != ((eye - x).dot(n) < 0.0) {
                        wi = -wi;
                    }
                    LightVertex {
                        slot: 0,
                        x,
                        n,
                        err: 1e-6 * rng.f32(),
                        wi,
                        beta: Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 20.0,
                        prim: prims
                            [((rng.f32() * prims.len() as f32) as usize).min(prims.len() - 1)],
                        mis: SubpathMis {
                            dvcm: (rng.f32() as f64 * 30.0 - 15.0).exp(),
                            dvc: (rng.f32() as f64 * 30.0 - 15.0).exp(),
                        },
                        depth: 1 + (rng.f32() * 6.0) as u32,
                    }
                })
                .collect();
            let mut blocks = [LightBlock::default(); 2];
            for (l, y) in vertices.iter().enumerate() {
                blocks[l / HALF].set(
                    l % HALF,
                    cfg.mis,
                    cfg.sampling,
                    &y.end(&scene),
                    y.depth as i32,
                );
            }
            let got = join::splat8(cfg.mis, !cfg.light_only, &eye, &blocks[0], &blocks[1]);
            for (l, y) in vertices.iter().enumerate() {
                let (block, bit) = (&blocks[l / HALF], 1 << (l % HALF));
                let glossy = matches!(scene.material_of(y.prim), Material::Glossy { .. });
                glossy_seen += usize::from(glossy);
                assert_eq!(block.scalar & bit != 0, glossy, "round {round} lane {l}");
                if block.lanes & bit == 0 {
                    scalar += usize::from(glossy);
                    continue;
                }
                lanes += 1;
                let want = splat_one(&scene, &cfg, area, y);
                // Too deep a vertex is masked by the caller, not by the lanes.
                let want = want.filter(|_| y.depth < cfg.max_depth);
                let got_lane = (got.bits & (1 << l) != 0 && y.depth < cfg.max_depth).then(|| {
                    let v = |c: usize| got.value[c].as_array()[l];
                    (
                        got.rays.lane(l),
                        got.pixel[l],
                        Vec3::new(v(0), v(1), v(2)),
                        got.weight.as_array()[l],
                    )
                });
                let bits = |r: &Ray, pixel: u32, value: Vec3, w: f32| {
                    let v = |v: Vec3| v.to_array().map(f32::to_bits);
                    (
                        v(r.origin),
                        v(r.dir),
                        r.tmax.to_bits(),
                        pixel,
                        v(value),
                        w.to_bits(),
                    )
                };
                assert_eq!(
                    got_lane.map(|(r, px, v, w)| bits(&r, px, v, w)),
                    want.as_ref()
                        .map(|(r, p)| bits(r, p.target, p.value, p.weight)),
                    "round {round} lane {l} {:?}",
                    cfg.mis
                );
                kept += usize::from(want.is_some());
            }
        }
        assert!(lanes > 10_000, "only {lanes} lane splats");
        assert!(kept > 3_000, "only {kept} lane splats reached a pixel");
        assert!(
            scalar > 1_000 && scalar == glossy_seen,
            "{scalar} of {glossy_seen} glossy"
        );
    }

    /// A ray's origin, direction and extent, as bits.
    fn ray_bits(r: Ray) -> Vec<u32> {
        let v3 = |v: Vec3| v.to_array().map(f32::to_bits);
        [v3(r.origin), v3(r.dir)]
            .concat()
            .into_iter()
            .chain([r.tmin.to_bits(), r.tmax.to_bits()])
            .collect()
    }

    /// [`emit_in_lanes`] queues exactly what [`emit_one_at_a_time`] queues, bit for bit:
    /// the paths (every field, and the streams' next numbers), their first rays, the (1, 1)
    /// shadow rays and contributions, in the same order, for every MIS mode, light tracing,
    /// short depths and a partial last batch. The scene has three lights: cornell.toml's,
    /// a small glass one (lit from both faces), and a huge one anchored at its surface.
    #[test]
    fn eight_lane_light_starts_match_one_at_a_time_bit_for_bit() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell.toml");
        let src = std::fs::read_to_string(path)
            .expect("cornell.toml")
            .replace("fov = 38.0", "fov = 38.0\nnear = 0.5")
            + "\n[materials.lens]\ntype = \"glass\"\nior = 1.5\n\n\
               [[sphere]]\ncentre = [0.6, 1.5, 0.3]\nradius = 0.1\nmaterial = \"lens\"\n\
               emission = [20.0, 16.0, 12.0]\n\n\
               [[sphere]]\ncentre = [0.0, 100002.5, 0.0]\nradius = 100000.0\n\
               material = \"lamp\"\nemission = [2e-11, 2e-11, 2e-11]\n";
        let scene = Scene::parse(&src, "cornell.toml")
            .expect("the scene parses")
            .with_size(64, 48);
        let lights = scene.lights();
        assert_eq!(lights.len(), 3);
        assert!(
            !lights.get(1).outward_only,
            "the glass light emits inward too"
        );
        let huge = lights.get(2).sphere;
        assert!(matches!(
            scene.geometry().spheres().anchor(huge),
            neumann_kernels::Anchor::Surface
        ));
        type Bits = Vec<u32>;
        let v3 = |v: Vec3| v.to_array().map(f32::to_bits);
        let path_bits = |p: &LightPath| -> Bits {
            let mut rng = p.rng.clone();
            let mut b = vec![p.slot, p.depth, p.light as u32, p.rr_scale.to_bits()];
            b.extend(v3(p.beta));
            b.extend(v3(p.y0));
            b.extend([p.cos_y0.to_bits(), p.emission_pdf_w.to_bits()]);
            b.extend([rng.f32().to_bits(), rng.f32().to_bits()]);
            assert_eq!(p.mis, SubpathMis::default());
            b
        };
        let pending_bits = |p: Pending| -> Bits {
            let mut b = vec![p.target, p.splat as u32, p.weight.to_bits(), p.strategy];
            b.extend(v3(p.value));
            b
        };
        let run = |lanes: bool, cfg: &BdptConfig, coords: &[(u64, u64, u32, u32)], seed: u64| {
            let (mut paths, mut rays, mut shadow, mut pending) = (
                Vec::new(),
                RayBatch::default(),
                RayBatch::default(),
                PendingBatch::default(),
            );
            let f = if lanes {
                emit_in_lanes
            } else {
                emit_one_at_a_time
            };
            f(
                &scene,
                cfg,
                coords,
                seed,
                &mut paths,
                &mut rays,
                &mut shadow,
                &mut pending,
            );
            let rays: Vec<Bits> = (0..rays.len()).map(|i| ray_bits(rays.get(i))).collect();
            let shadow: Vec<Bits> = (0..shadow.len()).map(|i| ray_bits(shadow.get(i))).collect();
            let pending: Vec<Bits> = (0..pending.len)
                .map(|i| pending_bits(pending.get(i)))
                .collect();
            (
                paths.iter().map(path_bits).collect::<Vec<Bits>>(),
                rays,
                shadow,
                pending,
            )
        };
        let (mut starts, mut splats, mut light_counts) = (0, 0, [0usize; 3]);
        for round in 0..60u64 {
            let cfg = BdptConfig {
                max_depth: [6, 6, 1, 2][round as usize % 4],
                light_only: round % 5 == 4,
                mis: [MisMode::Power, MisMode::Balance, MisMode::Uniform][round as usize % 3],
                ..BdptConfig::default()
            };
            // A 9 × 7 block of pixels, 3 samples each: 189 starts, the last batch partial.
            let coords: Vec<(u64, u64, u32, u32)> = (0..7u32)
                .flat_map(|y| (0..9u32).map(move |x| (x, y)))
                .flat_map(|(x, y)| {
                    (0..3u64).map(move |k| ((y * 64 + x) as u64, k + 3 * round, x, y))
                })
                .collect();
            let want = run(false, &cfg, &coords, round);
            let got = run(true, &cfg, &coords, round);
            assert_eq!(got, want, "round {round} {cfg:?}");
            starts += want.0.len();
            splats += want.3.len();
            let (mut paths, mut rays, mut shadow, mut pending) = (
                Vec::new(),
                RayBatch::default(),
                RayBatch::default(),
                PendingBatch::default(),
            );
            emit_one_at_a_time(
                &scene,
                &cfg,
                &coords,
                round,
                &mut paths,
                &mut rays,
                &mut shadow,
                &mut pending,
            );
            for p in &paths {
                light_counts[p.light] += 1;
            }
        }
        assert!(starts > 4_000, "only {starts} starts");
        assert!(splats > 4_000, "only {splats} (1, 1) splats");
        assert!(
            light_counts.iter().all(|&n| n > 100),
            "lights started from: {light_counts:?}"
        );
    }

    /// [`camera_starts_in_lanes`] makes exactly the paths and primary rays of
    /// [`camera_starts_one_at_a_time`], bit for bit, for an axis-aligned camera and an
    /// oblique one with a near plane, every MIS mode and a partial last batch.
    #[test]
    fn eight_lane_camera_starts_match_one_at_a_time_bit_for_bit() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell.toml");
        let src = std::fs::read_to_string(path).expect("cornell.toml");
        let v3 = |v: Vec3| v.to_array().map(f32::to_bits);
        let mut compared = 0;
        for (k, camera) in ["eye = [0.0, 1.0, 3.8]", "eye = [1.3, 1.7, 3.5]\nnear = 0.5"]
            .into_iter()
            .enumerate()
        {
            let scene = Scene::parse(
                &src.replace("eye = [0.0, 1.0, 3.8]", camera),
                "cornell.toml",
            )
            .expect("the scene parses")
            .with_size(61, 45);
            for (r, mis) in [MisMode::Power, MisMode::Balance, MisMode::Uniform]
                .into_iter()
                .enumerate()
            {
                let cfg = BdptConfig {
                    mis,
                    ..BdptConfig::default()
                };
                // Rows 40..45 of the image, 5 samples a pixel: 1525 paths, the last batch partial.
                let coords: Vec<(u64, u64, u32, u32)> = (40..45u32)
                    .flat_map(|y| (0..61u32).map(move |x| (x, y)))
                    .flat_map(|(x, y)| (0..5u64).map(move |s| ((y * 61 + x) as u64, s, x, y)))
                    .collect();
                let run = |lanes: bool| {
                    let (mut paths, mut rays) = (Vec::new(), RayBatch::default());
                    let f = if lanes {
                        camera_starts_in_lanes
                    } else {
                        camera_starts_one_at_a_time
                    };
                    f(
                        &scene,
                        &cfg,
                        &coords,
                        (k * 3 + r) as u64,
                        &mut paths,
                        &mut rays,
                    );
                    let paths: Vec<Vec<u32>> = paths
                        .iter()
                        .map(|p: &CameraPath| {
                            let mut rng = p.rng.clone();
                            let mut b = vec![
                                p.slot,
                                p.depth,
                                p.near_offset.to_bits(),
                                p.prev_light.is_some() as u32,
                            ];
                            b.extend(v3(p.beta));
                            b.extend(v3(p.prev_x));
                            b.extend([
                                p.mis.dvcm.to_bits() as u32,
                                (p.mis.dvcm.to_bits() >> 32) as u32,
                                p.mis.dvc.to_bits() as u32,
                            ]);
                            b.extend([rng.f32().to_bits(), rng.f32().to_bits()]);
                            b
                        })
                        .collect();
                    let rays: Vec<Vec<u32>> =
                        (0..rays.len()).map(|i| ray_bits(rays.get(i))).collect();
                    (paths, rays)
                };
                let (want, got) = (run(false), run(true));
                assert_eq!(want.0.len(), coords.len());
                assert_eq!(got, want, "{camera:?} {mis:?}");
                compared += want.0.len();
            }
        }
        assert_eq!(compared, 6 * 1525);
    }
}
