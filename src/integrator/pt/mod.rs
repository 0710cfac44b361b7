//! The path tracer: camera → light, with next-event estimation toward sphere lights
//! combined with BSDF sampling by multiple importance sampling (power heuristic), Russian
//! roulette and a maximum path length.
//!
//! A path's start and each of its vertices are written once, over the lane width
//! ([`start`], [`vertex`]); the reference ([`reference`]) takes one path at a time, the
//! wavefront ([`wavefront`]) eight at a time. Every path owns its random stream, so its
//! result depends on nothing else, and both give the same image, bit for bit.

pub mod reference;
pub mod wavefront;

use crate::bsdf::BsdfSample;
use crate::integrator::{PixelSampling, camera_sample};
use crate::lanes::{F, I, Int, Lanes, M, Mask, Real, V, V3};
use crate::material::{Sampling, Transport};
use crate::sampler::{Draws, Slot};
use crate::scene::{Hits, Scene};
use crate::spawn::{Rays, shadow_rays, spawn};
use crate::warp::power_heuristic;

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

/// A path in flight, one a lane.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Path<L: Lanes> {
    /// Index into the tile's sample values.
    slot: I<L>,
    draws: Draws<L>,
    /// Throughput: product of BSDF weights so far.
    beta: V<L>,
    /// Segments traced before the ray in flight.
    depth: I<L>,
    /// For MIS at an emitter hit: the BSDF density of the ray in flight, whether it came
    /// from a delta BSDF, the vertex it left, and the light that vertex lies on (-1: none).
    prev_pdf: F<L>,
    prev_delta: M<L>,
    prev_x: V<L>,
    prev_light: I<L>,
}

/// A sample to start: its slot in the tile, its pixel (index and coordinates) and its
/// index among the pixel's samples.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SampleAt {
    pub slot: u32,
    pub pixel: u64,
    pub index: u64,
    pub x: u32,
    pub y: u32,
}

/// Paths starting at `at(l)` in lane `l`: a point in the pixel drawn through the
/// filter, its camera ray.
#[inline(always)]
pub(super) fn start<L: Lanes>(
    scene: &Scene,
    ps: &PixelSampling,
    at: impl Fn(usize) -> SampleAt,
) -> (Path<L>, Rays<L>) {
    let at = crate::integrator::samples_at::<L>(at);
    let at = |l: usize| at[l];
    let (draws, x, y) = camera_sample::<L>(ps, at);
    let (o, d, _) = scene.camera().rays::<L>(x, y);
    let path = Path {
        slot: I::<L>::from_fn(|l| at(l).slot as i32),
        draws,
        beta: V3::splat(F::<L>::one()),
        depth: I::<L>::splat(0),
        prev_pdf: F::<L>::zero(),
        prev_delta: M::<L>::from_bool(true),
        prev_x: o,
        prev_light: I::<L>::splat(-1),
    };
    let ray = Rays {
        o,
        d,
        tmax: F::<L>::splat(f32::INFINITY),
    };
    (path, ray)
}

/// What one vertex of each lane's path gives.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Vertex<L: Lanes> {
    /// Radiance to add to the sample now (the background, or an emitter hit), in the lanes
    /// of `adds`.
    add: V<L>,
    adds: M<L>,
    /// Next-event estimates: in the lanes of `nee`, `nee_value` is added if the shadow ray
    /// is unblocked.
    shadow: Rays<L>,
    nee_value: V<L>,
    nee: M<L>,
    /// The continuation rays of the paths that go on (the lanes of `alive`).
    next: Rays<L>,
    alive: M<L>,
}

/// What a vertex reads besides its path.
#[derive(Clone, Copy)]
pub(super) struct Ctx<'a> {
    pub scene: &'a Scene,
    pub cfg: &'a PtConfig,
}

/// What a path whose ray left the scene adds to its sample: the background, through its
/// throughput.
#[inline(always)]
pub(super) fn escaped<L: Lanes>(scene: &Scene, p: &Path<L>) -> V<L> {
    let bg = scene.background();
    p.beta.mul_v(V3::broadcast(bg.x, bg.y, bg.z))
}

/// One vertex of each lane's path: its hit of primitive `prim` (-1: none) at `t` along
/// `ray`, emission, next-event estimation, and the next direction.
#[inline(always)]
pub(super) fn vertex<L: Lanes>(
    ctx: Ctx,
    p: &mut Path<L>,
    ray: &Rays<L>,
    (prim, t): (I<L>, F<L>),
    live: M<L>,
) -> Vertex<L> {
    let scene = ctx.scene;
    let miss = live & prim.lt(I::<L>::splat(0));
    let hit = live & !miss;
    let mut v = Vertex::<L> {
        add: escaped(scene, p),
        adds: miss,
        ..Default::default()
    };
    if !hit.any() {
        return v;
    }
    let s = scene.hits::<L>(I::<L>::select(hit, prim, I::<L>::splat(0)), ray.o, ray.d, t);
    p.draws.set_vertex(p.depth);
    let wo = -ray.d;
    let on_light = hit & s.light.gt(I::<L>::splat(-1));
    if on_light.any() {
        v.add = V3::select(on_light, emitted(ctx, p, &s, on_light), v.add);
        v.adds = v.adds | on_light;
    }
    let depth = p.depth + I::<L>::splat(1);
    let go_on = hit & depth.lt(I::<L>::splat(ctx.cfg.max_depth as i32));
    if !go_on.any() {
        return v;
    }
    let bsdf = scene.bsdfs::<L>(s.material);
    let lights = scene.lights();
    let nee = go_on & !bsdf.is_delta();
    if ctx.cfg.nee && !lights.is_empty() && nee.any() {
        next_event(ctx, p, &s, wo, &bsdf, nee, &mut v);
    }
    let bs = bsdf.sample(
        wo,
        s.n,
        &mut p.draws,
        go_on,
        (ctx.cfg.sampling, Transport::Radiance),
    );
    v.alive = go_on & bs.ok;
    let beta = scatter(ctx.cfg, p, &bs, depth, &mut v.alive);
    p.beta = beta;
    p.depth = depth;
    if v.alive.any() {
        p.draws.prepare(depth);
    }
    p.prev_pdf = bs.pdf;
    p.prev_delta = bs.delta;
    p.prev_x = s.x;
    p.prev_light = s.light;
    v.next = spawn::<L>(s.x, s.n, s.err, bs.wi);
    v
}

/// The emission of the lights the lanes of `m` hit, weighted against the light sampling
/// that could have found them.
#[inline(always)]
fn emitted<L: Lanes>(ctx: Ctx, p: &Path<L>, s: &Hits<L>, m: M<L>) -> V<L> {
    let lights = ctx.scene.lights();
    let j = I::<L>::select(m, s.light, I::<L>::splat(0));
    let le = crate::light::emission::<L>(lights, j);
    let mut w = F::<L>::one();
    let weighed = m & !p.prev_delta & p.depth.gt(I::<L>::splat(0));
    if ctx.cfg.nee && weighed.any() {
        let pl = lights.pdf::<L>(j, p.prev_x, s.x);
        let pl = F::<L>::select(p.prev_light.eq(j), F::<L>::zero(), pl);
        w = F::<L>::select(weighed, power_heuristic::<L>(p.prev_pdf, pl), w);
    }
    p.beta.mul_v(le) * w
}

/// Next-event estimation in the lanes of `m`: a light and a point on it, the shadow ray
/// toward it and what it adds if unblocked. Three numbers a lane, drawn whether or not
/// the light chosen is the one the point lies on (which it never samples).
#[inline(always)]
fn next_event<L: Lanes>(
    ctx: Ctx,
    p: &mut Path<L>,
    s: &Hits<L>,
    wo: V<L>,
    bsdf: &crate::bsdf::Bsdf<L>,
    m: M<L>,
    v: &mut Vertex<L>,
) {
    let lights = ctx.scene.lights();
    let j = lights.pick::<L>(&mut p.draws, m);
    let u = p.draws.get2_then(Slot::LightPoint, Slot::BsdfDir, m);
    let m = m & !s.light.eq(j);
    if !m.any() {
        return;
    }
    let ls = lights.sample::<L>(j, s.x, u);
    let e = bsdf.eval(wo, ls.wi, s.n, ctx.cfg.sampling);
    let w = power_heuristic::<L>(ls.pdf, e.pdf);
    let value = p.beta.mul_v(e.f).mul_v(ls.emission) * (ls.wi.dot(s.n).abs() * w / ls.pdf);
    let err_y = lights.point_errs::<L>(j, ls.point);
    let (ray, reaches) = shadow_rays::<L>(s.x, s.n, s.err, ls.point, err_y);
    v.shadow = ray;
    v.nee_value = value;
    v.nee = m & ls.ok & e.ok & value.max_element().gt(F::<L>::zero()) & reaches;
}

/// The throughput after sample `bs`, with Russian roulette from `rr_start` segments;
/// clears the lanes of `alive` whose path ends.
#[inline(always)]
fn scatter<L: Lanes>(
    cfg: &PtConfig,
    p: &mut Path<L>,
    bs: &BsdfSample<L>,
    depth: I<L>,
    alive: &mut M<L>,
) -> V<L> {
    let mut beta = V3::select(*alive, p.beta.mul_v(bs.weight), p.beta);
    let rr = *alive & !depth.lt(I::<L>::splat(cfg.rr_start as i32));
    if rr.any() {
        let q = beta.max_element().min(F::<L>::splat(0.95));
        let survive = p.draws.get1(Slot::Roulette, rr).lt(q);
        *alive = *alive & (!rr | survive);
        beta = V3::select(rr & survive, beta / q, beta);
    }
    *alive = *alive & beta.max_element().gt(F::<L>::zero());
    beta
}
