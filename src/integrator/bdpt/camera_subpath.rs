//! Camera subpaths: their primary rays and each vertex after, in lanes.

use super::vertex::SubpathVertex;
use super::{Ctx, Subpath, scatter};
use crate::bsdf::Bsdf;
use crate::integrator::mis::SubpathMis;
use crate::integrator::pt::SampleAt;
use crate::integrator::{PixelSampling, camera_sample};
use crate::lanes::{F, I, Int, Lanes, M, Mask, Real, V, V3};
use crate::material::Transport;
use crate::sampler::{Draws, Slot};
use crate::spawn::{Rays, spawn};

/// A camera subpath in flight.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CameraPath<L: Lanes> {
    pub slot: I<L>,
    pub draws: Draws<L>,
    pub beta: V<L>,
    /// Vertices so far (the eye not counted).
    pub depth: I<L>,
    pub mis: SubpathMis<L>,
    pub prev_x: V<L>,
    /// The light the previous vertex lies on (-1: none).
    pub prev_light: I<L>,
    /// Distance from the eye to the origin of the first ray (the near plane).
    pub near_offset: F<L>,
}

/// Camera subpaths starting for samples `at(l)`: a point in the pixel drawn through the
/// filter and its primary ray, with the camera's density and the near plane's distance
/// along the ray.
#[inline(always)]
pub(super) fn start<L: Lanes>(
    ctx: Ctx,
    ps: &PixelSampling,
    at: impl Fn(usize) -> SampleAt,
) -> (CameraPath<L>, Rays<L>) {
    let cam = ctx.scene.camera();
    let at = crate::integrator::samples_at::<L>(at);
    let at = |l: usize| at[l];
    let (draws, x, y) = camera_sample::<L>(ps, at);
    let (o, d, cos) = cam.rays::<L>(x, y);
    let path = CameraPath {
        slot: I::<L>::from_fn(|l| at(l).slot as i32),
        draws,
        beta: V3::splat(F::<L>::one()),
        depth: I::<L>::splat(0),
        mis: SubpathMis::camera(ctx.cfg.mis, cam.pdf_w::<L>(cos)),
        prev_x: o,
        prev_light: I::<L>::splat(-1),
        near_offset: F::<L>::splat(cam.near as f32) / cos,
    };
    let ray = Rays {
        o,
        d,
        tmax: F::<L>::splat(f32::INFINITY),
    };
    (path, ray)
}

/// A camera subpath vertex, as the strategies that end there read it.
#[derive(Clone, Copy, Debug, Default)]
pub struct CameraVertex<L: Lanes> {
    /// The vertex as a join reads it (its `depth` counts from 1, so it ends strategies
    /// with t = depth + 1), and its BSDF.
    pub end: SubpathVertex<L>,
    pub bsdf: Bsdf<L>,
    /// The light it lies on (-1: none), and what an emitter hit's weight reads: the
    /// squared length and the cosine of the segment that reached it, and the vertex before.
    pub light: I<L>,
    pub dist2: F<L>,
    pub cos_in: F<L>,
    pub prev_x: V<L>,
    pub prev_light: I<L>,
    /// Next-event estimation's light and numbers, drawn in the lanes of `drew`.
    pub nee_light: I<L>,
    pub nee_u: [F<L>; 2],
    pub drew: M<L>,
    /// Lanes that hold a vertex (a hit at a positive cosine).
    pub surface: M<L>,
    /// Lanes whose vertex can be connected: non-delta, and short of the last segment.
    pub joinable: M<L>,
}

/// One step of each lane's camera subpath.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Step<L: Lanes> {
    pub vertex: CameraVertex<L>,
    /// Lanes whose ray left the scene: they see the background (strategy (0, depth + 2)
    /// with the depth before the step), weighted by `beta`.
    pub escaped: M<L>,
    pub escaped_beta: V<L>,
    pub escaped_depth: I<L>,
    /// The continuation rays of the subpaths that go on.
    pub next: Rays<L>,
    pub alive: M<L>,
}

/// Each lane's subpath arrives at its hit of primitive `prim` (-1: none) at `t` along
/// `ray`. Next-event estimation's light and numbers are the first draws at a vertex that
/// can use them; then the MIS state is updated on arrival, the vertex recorded, and the
/// next direction sampled.
#[inline(always)]
pub(super) fn step<L: Lanes>(
    ctx: Ctx,
    p: &mut CameraPath<L>,
    ray: &Rays<L>,
    (prim, t): (I<L>, F<L>),
    live: M<L>,
) -> Step<L> {
    let scene = ctx.scene;
    let miss = live & prim.lt(I::<L>::splat(0));
    let hit = live & !miss;
    let mut step = Step {
        escaped: miss,
        escaped_beta: p.beta,
        escaped_depth: p.depth,
        ..Step::default()
    };
    step.vertex.end.slot = p.slot;
    if !hit.any() {
        return step;
    }
    let s = scene.hits::<L>(I::<L>::select(hit, prim, I::<L>::splat(0)), ray.o, ray.d, t);
    let bsdf = scene.bsdfs::<L>(s.material);
    p.draws.set_vertex(p.depth);
    let max_depth = I::<L>::splat(ctx.cfg.max_depth as i32);
    let lights = scene.lights();
    let drew = if lights.is_empty() {
        M::<L>::from_bool(false)
    } else {
        hit & (p.depth + I::<L>::splat(1)).lt(max_depth) & !bsdf.is_delta()
    };
    let (mut nee_light, mut nee_u) = (I::<L>::splat(0), [F::<L>::zero(); 2]);
    if drew.any() {
        nee_light = lights.pick::<L>(&mut p.draws, drew);
        nee_u = p.draws.get2_then(Slot::LightPoint, Slot::BsdfDir, drew);
    }
    let wo = -ray.d;
    let cos_in = wo.dot(s.n).abs();
    let surface = hit & cos_in.gt(F::<L>::zero());
    let first = p.depth.eq(I::<L>::splat(0));
    let dist = F::<L>::select(first, t + p.near_offset, t);
    let mut mis = p.mis;
    mis.hit(ctx.cfg.mis, dist * dist, cos_in);
    let sd = L::mask_to_d(surface);
    p.mis.dvcm = crate::lanes::D::<L>::select(sd, mis.dvcm, p.mis.dvcm);
    p.mis.dvc = crate::lanes::D::<L>::select(sd, mis.dvc, p.mis.dvc);
    let depth = p.depth + I::<L>::splat(1);
    let go_on = surface & depth.lt(max_depth);
    step.vertex = CameraVertex {
        end: SubpathVertex {
            slot: p.slot,
            x: s.x,
            n: s.n,
            err: s.err,
            to_prev: wo,
            beta: p.beta,
            material: s.material,
            mis: p.mis,
            depth,
        },
        bsdf,
        light: s.light,
        dist2: dist * dist,
        cos_in,
        prev_x: p.prev_x,
        prev_light: p.prev_light,
        nee_light,
        nee_u,
        drew,
        surface,
        joinable: go_on & !bsdf.is_delta(),
    };
    if !go_on.any() {
        return step;
    }
    let sub = Subpath {
        beta: &mut p.beta,
        mis: &mut p.mis,
        draws: &mut p.draws,
        rr_scale: F::<L>::one(),
        depth,
    };
    let (dir, alive) = scatter(ctx, &bsdf, (wo, s.n), Transport::Radiance, sub, go_on);
    if alive.any() {
        p.draws.prepare(depth);
    }
    p.depth = depth;
    p.prev_x = s.x;
    p.prev_light = s.light;
    step.alive = alive;
    step.next = spawn::<L>(s.x, s.n, s.err, dir);
    step
}
