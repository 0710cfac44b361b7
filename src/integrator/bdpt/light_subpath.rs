//! Light subpaths: their starts on the lights and each vertex after, in lanes.

use glam::DVec3;

use super::vertex::SubpathVertex;
use super::{Ctx, LIGHT_STREAM, Subpath, scatter};
use crate::integrator::mis::SubpathMis;
use crate::integrator::pt::SampleAt;
use crate::lanes::{
    D, F, I, Int, Lanes, M, Mask, Real, V, V3, VD, lanes, lanes64, math, narrow3, widen3,
};
use crate::light::{Cut, cap_normal};
use crate::material::Transport;
use crate::sampler::{Draws, Sampler, Slot};
use crate::spawn::{Rays, spawn};
use crate::warp::{cosine_hemisphere, to_world, uniform_sphere};

/// A light subpath in flight.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LightPath<L: Lanes> {
    pub slot: I<L>,
    pub draws: Draws<L>,
    pub beta: V<L>,
    /// `1 / max(β₀)`: Russian roulette weighs the throughput against the emitted one.
    pub rr_scale: F<L>,
    /// Segments from the light.
    pub depth: I<L>,
    pub mis: SubpathMis<L>,
    pub light: I<L>,
    pub y0: V<L>,
    pub cos_y0: F<L>,
    pub emission_pdf_w: F<L>,
}

/// Where light subpaths start, as strategy (1, 1) reads it.
#[derive(Clone, Copy, Debug, Default)]
pub struct LightStart<L: Lanes> {
    pub slot: I<L>,
    /// The point, the light's normal there, its offset bound.
    pub y0: V<L>,
    pub n: V<L>,
    pub err: F<L>,
    /// The light's selection probability per unit area, its radiance.
    pub area_pdf: F<L>,
    pub emission: V<L>,
    /// Lanes with a start: the direction leaves the emitting face, with positive density.
    pub ok: M<L>,
}

/// Light subpaths starting for samples `at(l)`: a light chosen by power, a uniform point on
/// it (on the cap of its start cut, [`crate::light::SphereLight::start_cut`]), a
/// cosine-distributed direction from the chosen face (the outer one only where the
/// inner cannot be seen), and the first ray. Six numbers of the sample's light stream.
#[inline(always)]
pub(super) fn start<L: Lanes>(
    ctx: Ctx,
    sampler: &Sampler,
    at: impl Fn(usize) -> SampleAt,
) -> (LightStart<L>, LightPath<L>, Rays<L>) {
    let lights = ctx.scene.lights();
    let at = crate::integrator::samples_at::<L>(at);
    let at = |l: usize| at[l];
    let mut draws = Draws::<L>::new(&sampler.stream(LIGHT_STREAM), |l| {
        let a = at(l);
        (a.pixel, a.index)
    });
    draws.set_vertex(I::<L>::splat(0));
    let all = M::<L>::from_bool(true);
    let j = lights.pick::<L>(&mut draws, all);
    let light = |l: usize| lights.get(j.lane(l) as usize);
    let u = draws.get2(Slot::LightPoint, all);
    let c = VD::<L>::new(
        lanes64::<L>(|l| light(l).centre.x),
        lanes64::<L>(|l| light(l).centre.y),
        lanes64::<L>(|l| light(l).centre.z),
    );
    let r = lanes64::<L>(|l| light(l).radius);
    let n = start_normal::<L>(|l| light(l).start_cut, u);
    let (y0, ns) = (narrow3::<L>(c + n * r), narrow3::<L>(n));
    let mut outward = 0;
    for l in 0..L::N {
        outward |= (light(l).outward_only as u32) << l;
    }
    let inward =
        draws.get1(Slot::BsdfLobe, all).lt(F::<L>::splat(0.5)) & !M::<L>::from_bitmask(outward);
    let face = V3::select(inward, -ns, ns);
    let dir = to_world::<L>(cosine_hemisphere::<L>(draws.get2(Slot::BsdfDir, all)), face);
    let cos_y0 = dir.dot(face);
    let area_pdf = lanes::<L>(|l| light(l).area_pdf);
    let emission_pdf_w = lights.emission_pdf::<L>(j, cos_y0);
    let ok = cos_y0.gt(F::<L>::zero()) & emission_pdf_w.gt(F::<L>::zero());
    let err = lights.point_errs::<L>(j, y0);
    let emission = crate::light::emission::<L>(lights, j);
    let slot = I::<L>::from_fn(|l| at(l).slot as i32);
    let beta = emission * (cos_y0 / emission_pdf_w);
    let path = LightPath {
        slot,
        draws,
        beta,
        rr_scale: F::<L>::one() / beta.max_element(),
        depth: I::<L>::splat(0),
        mis: SubpathMis::default(),
        light: j,
        y0,
        cos_y0,
        emission_pdf_w,
    };
    let start = LightStart {
        slot,
        y0,
        n: ns,
        err,
        area_pdf,
        emission,
        ok,
    };
    (start, path, spawn::<L>(y0, ns, err, dir))
}

/// The normal at each lane's start: uniform over the sphere, or over the cap of the light's
/// start cut.
#[inline(always)]
fn start_normal<L: Lanes>(cut: impl Fn(usize) -> Option<Cut>, u: [F<L>; 2]) -> VD<L> {
    let whole = widen3::<L>(uniform_sphere::<L>(u));
    let h = lanes64::<L>(|l| cut(l).map_or(0.0, |k| k.height));
    let capped = h.gt(D::<L>::zero());
    if !capped.any() {
        return whole;
    }
    let axis = |f: fn(DVec3) -> f64| lanes64::<L>(|l| cut(l).map_or(0.0, |k| f(k.axis)));
    let axis = VD::<L>::new(axis(|a| a.x), axis(|a| a.y), axis(|a| a.z));
    let (sp, cp) = math::sin_cos(F::<L>::splat(std::f32::consts::TAU) * u[1]);
    let cap = cap_normal::<L>(axis, h, L::widen(u[0]), [L::widen(sp), L::widen(cp)]);
    V3::select(capped, cap, whole)
}

/// One vertex of each lane's light subpath.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Step<L: Lanes> {
    /// The vertex, stored in the lanes of `stored` (non-delta surfaces).
    pub vertex: SubpathVertex<L>,
    pub stored: M<L>,
    /// The continuation rays of the subpaths that go on.
    pub next: Rays<L>,
    pub alive: M<L>,
}

/// Each lane's subpath arrives at its hit of primitive `prim` (-1: none) at `t` along
/// `ray`: its MIS state is updated, the vertex stored if it can be joined, and the next
/// direction sampled (a further vertex is useful only if it can still be part of a path of
/// at most `max_depth` segments).
#[inline(always)]
pub(super) fn step<L: Lanes>(
    ctx: Ctx,
    p: &mut LightPath<L>,
    ray: &Rays<L>,
    (prim, t): (I<L>, F<L>),
    live: M<L>,
) -> Step<L> {
    let mut out = Step::<L>::default();
    let hit = live & !prim.lt(I::<L>::splat(0));
    if !hit.any() {
        return out;
    }
    let scene = ctx.scene;
    let s = scene.hits::<L>(I::<L>::select(hit, prim, I::<L>::splat(0)), ray.o, ray.d, t);
    let wi = -ray.d;
    let cos_in = wi.dot(s.n).abs();
    let arrived = hit & cos_in.gt(F::<L>::zero());
    if !arrived.any() {
        return out;
    }
    if !ctx.cfg.light_only {
        arrive(ctx, p, &s, (t, cos_in), arrived);
    }
    p.depth = p.depth + I::<L>::splat(1);
    p.draws.set_vertex(p.depth);
    let bsdf = scene.bsdfs::<L>(s.material);
    out.stored = arrived & !bsdf.is_delta();
    out.vertex = SubpathVertex {
        slot: p.slot,
        x: s.x,
        n: s.n,
        err: s.err,
        to_prev: wi,
        beta: p.beta,
        material: s.material,
        mis: p.mis,
        depth: p.depth,
    };
    let room = (p.depth + I::<L>::splat(2)).gt(I::<L>::splat(ctx.cfg.max_depth as i32));
    let go_on = arrived & !room;
    if !go_on.any() {
        return out;
    }
    let sub = Subpath {
        beta: &mut p.beta,
        mis: &mut p.mis,
        draws: &mut p.draws,
        rr_scale: p.rr_scale,
        depth: p.depth,
    };
    let (dir, alive) = scatter(ctx, &bsdf, (wi, s.n), Transport::Importance, sub, go_on);
    if alive.any() {
        p.draws.prepare(p.depth + I::<L>::splat(1));
    }
    out.alive = alive;
    out.next = spawn::<L>(s.x, s.n, s.err, dir);
    out
}

/// The MIS state on arrival at surface `s` over a segment of length `t` with cosine `cos`
/// there: at the first hit built from the emission (where next-event estimation from this
/// vertex would have picked the start point), after that updated.
#[inline(always)]
fn arrive<L: Lanes>(
    ctx: Ctx,
    p: &mut LightPath<L>,
    s: &crate::scene::Hits<L>,
    (t, cos): (F<L>, F<L>),
    m: M<L>,
) {
    let m_ = ctx.cfg.mis;
    let first = m & p.depth.eq(I::<L>::splat(0));
    let mut mis = p.mis;
    mis.hit(m_, t * t, cos);
    if first.any() {
        let nee = ctx.scene.lights().pdf::<L>(p.light, s.x, p.y0);
        let nee = F::<L>::select(s.light.eq(p.light), F::<L>::zero(), nee);
        let start = SubpathMis::<L>::light_first_hit(m_, nee, p.emission_pdf_w, [p.cos_y0, cos]);
        let f = L::mask_to_d(first);
        mis.dvcm = crate::lanes::D::<L>::select(f, start.dvcm, mis.dvcm);
        mis.dvc = crate::lanes::D::<L>::select(f, start.dvc, mis.dvc);
    }
    let md = L::mask_to_d(m);
    p.mis.dvcm = crate::lanes::D::<L>::select(md, mis.dvcm, p.mis.dvcm);
    p.mis.dvc = crate::lanes::D::<L>::select(md, mis.dvc, p.mis.dvc);
}
